#include "train/metrics_log.h"

#include <fstream>
#include <string>
#include <vector>

#include "engine/atomic_file.h"

namespace posefree {
namespace {

nlohmann::json to_json(const HeldOut& h) {
  return {{"n", h.n}, {"iou", h.iou}, {"proj2d_5px", h.proj2d_5px}, {"add_0.1d", h.add_01d},
          {"iou_initial", h.iou_initial}, {"proj2d_5px_initial", h.proj2d_5px_initial},
          {"add_0.1d_initial", h.add_01d_initial}};
}

}  // namespace

nlohmann::json to_json(const IterationMetrics& m) {
  nlohmann::json j{{"iteration", m.iteration}, {"phase", m.phase}, {"world_size", m.world_size},
                   {"replica_max_abs_diff", m.replica_max_abs_diff}, {"samples", m.samples},
                   {"samples_per_s", m.samples_per_s}, {"elapsed_s", m.elapsed_s}, {"rollout_s", m.rollout_s}, {"update_s", m.update_s},
                   {"communication_s", m.communication_s},
                   {"episodes", m.episodes}, {"episode_return", m.episode_return}, {"final_iou", m.final_iou},
                   {"goal_rate", m.goal_rate}, {"mean_iou", m.mean_iou},
                   {"final_rotation_error_deg", m.final_rotation_deg}, {"final_proj2d_px", m.final_proj2d_px}};
  if (m.phase == "imitation" || m.imitation_updates > 0 || m.imitation_loss > 0) {
    j["teacher_steps"] = m.teacher_steps;
    j["imitation_loss"] = m.imitation_loss;
    j["kl_rotation"] = m.kl_rotation;
    j["kl_translation"] = m.kl_translation;
    j["agreement_rotation"] = m.agreement_rotation;
    j["agreement_translation"] = m.agreement_translation;
    j["imitation_updates"] = m.imitation_updates;
    if (m.mask_loss > 0) j["mask_loss"] = m.mask_loss;
  }
  if (m.ppo_updates > 0) {
    j["policy_loss"] = m.policy_loss;
    j["entropy"] = m.entropy;
    j["approx_kl"] = m.approx_kl;
    j["clip_fraction"] = m.clip_fraction;
    j["ppo_updates"] = m.ppo_updates;
  }
  j["value_loss"] = m.value_loss;
  j["vtrace_value_loss"] = m.vtrace_value_loss;
  j["vtrace_rho"] = m.vtrace_rho;
  j["vtrace_rho_clipped"] = m.vtrace_rho_clipped;
  j["vtrace_target"] = m.vtrace_target;
  j["vtrace_updates"] = m.vtrace_updates;
  if (m.evaluated) {
    j["heldout"] = to_json(m.heldout);
    if (m.heldout_objects.size() > 1)
      for (const auto& [id, h] : m.heldout_objects) j["heldout_objects"][std::to_string(id)] = to_json(h);
  }
  return j;
}

nlohmann::json trim_metrics_log(const std::filesystem::path& path, int iteration) {
  std::ifstream in(path);
  if (!in) return nullptr;
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  std::string kept;
  nlohmann::json last;
  for (size_t i = 0; i < lines.size(); ++i) {
    if (lines[i].empty()) continue;
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(lines[i]);
    } catch (const nlohmann::json::exception& e) {
      if (i + 1 == lines.size()) break;  // the tail of a write a kill cut short
      throw std::invalid_argument(path.string() + ":" + std::to_string(i + 1) + ": not a JSON line (" + e.what() + ")");
    }
    if (j.value("iteration", 0) > iteration) continue;
    kept += lines[i] + '\n';
    last = std::move(j);
  }
  write_file_atomically(path, kept);
  return last;
}

}  // namespace posefree
