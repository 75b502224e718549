#include "train/metrics_log.h"

#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include "engine/atomic_file.h"

namespace posefree {
namespace {

// Old flat key -> today's key (every key an old line can hold but "iteration" and "phase").
const std::vector<std::pair<const char*, const char*>> kRenamed = {
    {"samples", "global_step"}, {"samples_per_s", "charts/SPS"},
    {"world_size", "distributed/world_size"}, {"replica_max_abs_diff", "distributed/replica_max_abs_diff"},
    {"elapsed_s", "time/elapsed_s"}, {"rollout_s", "time/rollout_s"}, {"update_s", "time/update_s"},
    {"communication_s", "time/communication_s"},
    {"episodes", "charts/episodes"}, {"episode_return", "charts/episodic_return"},
    {"final_iou", "charts/final_iou"}, {"goal_rate", "charts/goal_rate"}, {"mean_iou", "charts/mean_iou"},
    {"final_rotation_error_deg", "charts/final_rotation_error_deg"}, {"final_proj2d_px", "charts/final_proj2d_px"},
    {"teacher_steps", "imitation/teacher_steps"}, {"imitation_loss", "losses/imitation_loss"},
    {"kl_rotation", "imitation/kl_rotation"}, {"kl_translation", "imitation/kl_translation"},
    {"agreement_rotation", "imitation/agreement_rotation"},
    {"agreement_translation", "imitation/agreement_translation"},
    {"imitation_updates", "imitation/updates"}, {"mask_loss", "losses/mask_loss"},
    {"policy_loss", "losses/policy_loss"}, {"entropy", "losses/entropy"}, {"approx_kl", "losses/approx_kl"},
    {"clip_fraction", "losses/clipfrac"}, {"ppo_updates", "ppo/updates"}, {"value_loss", "losses/value_loss"},
    {"vtrace_value_loss", "losses/vtrace_value_loss"}, {"vtrace_rho", "vtrace/rho"},
    {"vtrace_rho_clipped", "vtrace/rho_clipped"}, {"vtrace_target", "vtrace/target"},
    {"vtrace_updates", "vtrace/updates"},
};

// Held-out figures under `prefix` ("eval/" for all instances, "eval/obj_ID/" per object).
void put_heldout(nlohmann::json& j, const std::string& prefix, const HeldOut& h) {
  j[prefix + "n"] = h.n;
  j[prefix + "iou"] = h.iou;
  j[prefix + "proj2d_5px"] = h.proj2d_5px;
  j[prefix + "add_0.1d"] = h.add_01d;
  j[prefix + "iou_initial"] = h.iou_initial;
  j[prefix + "proj2d_5px_initial"] = h.proj2d_5px_initial;
  j[prefix + "add_0.1d_initial"] = h.add_01d_initial;
}

// put_heldout's figures read back (0 for a key the line lacks).
HeldOut get_heldout(const nlohmann::json& j, const std::string& prefix) {
  const auto get = [&](const char* key) { return j.value(prefix + key, 0.0); };
  return {.n = j.value(prefix + "n", 0), .iou = get("iou"), .proj2d_5px = get("proj2d_5px"), .add_01d = get("add_0.1d"),
          .iou_initial = get("iou_initial"), .proj2d_5px_initial = get("proj2d_5px_initial"),
          .add_01d_initial = get("add_0.1d_initial")};
}

// An old line's nested held-out object, under `prefix`.
void put_old_heldout(nlohmann::json& j, const std::string& prefix, const nlohmann::json& h) {
  for (const auto& [key, value] : h.items()) j[prefix + key] = value;
}

}  // namespace

nlohmann::json to_json(const IterationMetrics& m) {
  nlohmann::json j{{"iteration", m.iteration}, {"phase", m.phase}, {"global_step", m.samples},
                   {"charts/SPS", m.samples_per_s},
                   {"distributed/world_size", m.world_size},
                   {"distributed/replica_max_abs_diff", m.replica_max_abs_diff},
                   {"time/elapsed_s", m.elapsed_s}, {"time/rollout_s", m.rollout_s}, {"time/update_s", m.update_s},
                   {"time/communication_s", m.communication_s},
                   {"charts/episodes", m.episodes}, {"charts/episodic_return", m.episode_return},
                   {"charts/final_iou", m.final_iou}, {"charts/goal_rate", m.goal_rate},
                   {"charts/mean_iou", m.mean_iou}, {"charts/final_rotation_error_deg", m.final_rotation_deg},
                   {"charts/final_proj2d_px", m.final_proj2d_px}};
  if (m.phase == "imitation" || m.imitation_updates > 0 || m.imitation_loss > 0) {
    j.update({{"imitation/teacher_steps", m.teacher_steps}, {"losses/imitation_loss", m.imitation_loss},
              {"imitation/kl_rotation", m.kl_rotation}, {"imitation/kl_translation", m.kl_translation},
              {"imitation/agreement_rotation", m.agreement_rotation},
              {"imitation/agreement_translation", m.agreement_translation},
              {"imitation/updates", m.imitation_updates}});
    if (m.mask_loss > 0) j["losses/mask_loss"] = m.mask_loss;
  }
  if (m.ppo_updates > 0)
    j.update({{"losses/policy_loss", m.policy_loss}, {"losses/entropy", m.entropy},
              {"losses/approx_kl", m.approx_kl}, {"losses/clipfrac", m.clip_fraction}, {"ppo/updates", m.ppo_updates}});
  j.update({{"losses/value_loss", m.value_loss}, {"losses/vtrace_value_loss", m.vtrace_value_loss},
            {"vtrace/rho", m.vtrace_rho}, {"vtrace/rho_clipped", m.vtrace_rho_clipped},
            {"vtrace/target", m.vtrace_target}, {"vtrace/updates", m.vtrace_updates}});
  if (m.evaluated) {
    j["eval/set"] = m.eval_set;
    if (m.eval_set == "validation") j["eval/best"] = m.best;
    put_heldout(j, "eval/", m.heldout);
    if (m.heldout_objects.size() > 1)
      for (const auto& [id, h] : m.heldout_objects) put_heldout(j, "eval/obj_" + std::to_string(id) + "/", h);
  }
  return j;
}

nlohmann::json upgrade_metrics_line(const nlohmann::json& line) {
  if (!line.is_object() || line.contains("global_step")) return line;
  nlohmann::json j = line;
  for (const auto& [old_key, new_key] : kRenamed)
    if (auto it = j.find(old_key); it != j.end()) {
      j[new_key] = *it;
      j.erase(old_key);
    }
  if (auto it = j.find("heldout"); it != j.end()) {
    put_old_heldout(j, "eval/", *it);
    j.erase("heldout");
  }
  if (auto it = j.find("heldout_objects"); it != j.end()) {
    for (const auto& [id, h] : it->items()) put_old_heldout(j, "eval/obj_" + id + "/", h);
    j.erase("heldout_objects");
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
      j = upgrade_metrics_line(nlohmann::json::parse(lines[i]));
    } catch (const nlohmann::json::exception& e) {
      if (i + 1 == lines.size()) break;  // the tail of a write a kill cut short
      throw std::invalid_argument(path.string() + ":" + std::to_string(i + 1) + ": not a JSON line (" + e.what() + ")");
    }
    if (j.value("iteration", 0) > iteration) continue;
    kept += j.dump() + '\n';
    last = std::move(j);
  }
  write_file_atomically(path, kept);
  return last;
}

ValidationProgress validation_progress(const std::filesystem::path& path) {
  ValidationProgress progress;
  std::ifstream in(path);
  for (std::string line; std::getline(in, line);) {
    if (line.empty()) continue;
    const nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
    if (!j.is_object() || j.value("eval/set", "") != "validation") continue;
    progress.add(get_heldout(j, "eval/"), j.value("iteration", 0));
  }
  return progress;
}

}  // namespace posefree
