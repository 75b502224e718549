#include "train/policy.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "envs/episode_source.h"  // mix_seed

namespace posefree {
namespace {

namespace nn = torch::nn;

nn::Sequential conv(nn::Sequential seq, int in, int out, int kernel, int stride, int dilation = 1) {
  seq->push_back(nn::Conv2d(
      nn::Conv2dOptions(in, out, kernel).stride(stride).padding(dilation * (kernel / 2)).dilation(dilation)));
  seq->push_back(nn::LeakyReLU(nn::LeakyReLUOptions().negative_slope(0.1)));
  return seq;
}

// FlowNet-S's first ten convolutions, as DeepIM uses them (docs/training.md).
nn::Sequential flownet_backbone(int channels) {
  nn::Sequential s;
  const int layers[10][4] = {{channels, 64, 7, 2}, {64, 128, 5, 2},  {128, 256, 5, 2}, {256, 256, 3, 1},
                             {256, 512, 3, 2},    {512, 512, 3, 1},  {512, 512, 3, 2}, {512, 512, 3, 1},
                             {512, 1024, 3, 2},   {1024, 1024, 3, 1}};
  for (const auto& l : layers) conv(s, l[0], l[1], l[2], l[3]);
  return s;
}

// Four strided convolutions (1/16 of the state's size, 64 channels): about 100 times fewer
// multiply-adds than FlowNet-S at the same input, for 2-core CPU runs.
nn::Sequential light_backbone(int channels) {
  nn::Sequential s;
  conv(s, channels, 32, 5, 2);
  conv(s, 32, 32, 3, 2);
  conv(s, 32, 64, 3, 2);
  conv(s, 64, 64, 3, 2);
  return s;
}

// Seven 3x3 convolutions (32-64-64-128-128-128-256 channels, four of them strided: 1/16 of the
// state's size, as light): full-resolution first layers keep the one-pixel offsets between the
// observed and the rendered channels that precise steps depend on. About ten times light's
// multiply-adds, a twentieth of FlowNet-S's at the same input.
nn::Sequential medium_backbone(int channels) {
  nn::Sequential s;
  conv(s, channels, 32, 3, 1);
  conv(s, 32, 64, 3, 2);
  conv(s, 64, 64, 3, 1);
  conv(s, 64, 128, 3, 2);
  conv(s, 128, 128, 3, 1);
  conv(s, 128, 128, 3, 2);
  conv(s, 128, 256, 3, 2);
  return s;
}

nn::Sequential mlp(int in, int hidden) {
  nn::Sequential s;
  s->push_back(nn::Linear(in, hidden));
  s->push_back(nn::LeakyReLU(nn::LeakyReLUOptions().negative_slope(0.1)));
  s->push_back(nn::Linear(hidden, hidden));
  s->push_back(nn::LeakyReLU(nn::LeakyReLUOptions().negative_slope(0.1)));
  return s;
}

}  // namespace

// Four convolutions down to a quarter of the state's size (two of them dilated: a receptive field
// of about 60 state pixels, the whole object at the zoom's scale), one back up at half size
// with the first layer's features (the outline's detail), logits at half size upsampled
// bilinearly to the state's. About 30 M multiply-adds per 64 x 48 state, three and a half times
// the light network's.
SegmenterImpl::SegmenterImpl() {
  down1 = register_module("down1", conv(nn::Sequential(), 4, 16, 3, 2));
  down2 = register_module("down2", conv(nn::Sequential(), 16, 32, 3, 2));
  context = register_module("context", conv(conv(nn::Sequential(), 32, 64, 3, 1, 2), 64, 64, 3, 1, 4));
  up = register_module("up", conv(nn::Sequential(), 64 + 16, 32, 3, 1));
  logits = register_module("logits", nn::Conv2d(nn::Conv2dOptions(32, 1, 1)));
}

namespace {

// y resized bilinearly to the height and width of `like`.
torch::Tensor resize_like(const torch::Tensor& y, const torch::Tensor& like) {
  namespace F = torch::nn::functional;
  return F::interpolate(y, F::InterpolateFuncOptions()
                               .size(std::vector<int64_t>{like.size(2), like.size(3)})
                               .mode(torch::kBilinear)
                               .align_corners(false));
}

}  // namespace

torch::Tensor SegmenterImpl::forward(const torch::Tensor& x) {
  const auto half = down1->forward(x);
  const auto context_features = resize_like(context->forward(down2->forward(half)), half);
  const auto y = logits->forward(up->forward(torch::cat({context_features, half}, 1)));
  return resize_like(y, x).squeeze(1);
}

namespace {

torch::Tensor gaussian_log_prob(const torch::Tensor& mean, const torch::Tensor& log_std,
                                const torch::Tensor& x) {
  const auto z = (x - mean) * torch::exp(-log_std);
  return (-0.5 * z * z - log_std - 0.5 * std::log(2 * M_PI)).sum(-1);
}

}  // namespace

PolicyNetImpl::PolicyNetImpl(const NetworkConfig& config, int state_width, int state_height)
    : config_(config), state_width_(state_width), state_height_(state_height) {
  if (config.mask_head && config.segmenter)
    throw std::invalid_argument("network: mask_head and segmenter are two ways to learn the mask: set one of them");
  // The segmenter's prediction is a ninth input channel.
  const int channels = kStateChannels + (config.segmenter ? 1 : 0);
  if (config.backbone == "flownet") backbone = flownet_backbone(channels);
  else if (config.backbone == "light") backbone = light_backbone(channels);
  else if (config.backbone == "medium") backbone = medium_backbone(channels);
  else throw std::invalid_argument("network: unknown backbone '" + config.backbone + "' (light, medium or flownet)");
  register_module("backbone", backbone);
  int64_t features = 0;
  {
    torch::NoGradGuard no_grad;
    features = backbone->forward(torch::zeros({1, channels, state_height, state_width})).numel();
  }
  rotation_branch = register_module("rotation_branch", mlp(int(features), config.hidden));
  translation_branch = register_module("translation_branch", mlp(int(features), config.hidden));
  const int rot_out = config.discrete ? kNumDiscreteActions : 4;
  const int trans_out = config.discrete ? kNumDiscreteActions : 3;
  rotation_head = register_module("rotation_head", nn::Linear(config.hidden, rot_out));
  translation_head = register_module("translation_head", nn::Linear(config.hidden, trans_out));
  value_head = register_module("value_head", mlp(2 * config.hidden, config.hidden));
  value_head->push_back(nn::Linear(config.hidden, 1));
  if (config.mask_head) {
    mask_height_ = mask_head_size(state_height), mask_width_ = mask_head_size(state_width);
    mask_head = register_module("mask_head", nn::Linear(features, mask_height_ * mask_width_));
  }
  if (config.segmenter) segmenter = register_module("segmenter", Segmenter());
  log_std = register_parameter("log_std", torch::full({7}, -0.5), !config.discrete);
  // Small initial heads: the first policy is close to uniform (or to the no-op mean).
  for (auto* head : {&rotation_head, &translation_head}) {
    torch::NoGradGuard no_grad;
    (*head)->weight.mul_(0.01);
    (*head)->bias.zero_();
  }
}

PolicyOutput PolicyNetImpl::forward(const torch::Tensor& states) {
  auto x = states.permute({0, 3, 1, 2}).to(torch::kFloat32).div(255.0).sub(0.5);
  torch::Tensor mask;
  if (segmenter) {
    mask = segmenter->forward(x.slice(1, 0, 4));  // observed RGB and the box
    // Detached: the policy reads the prediction as the mask policies read a target mask, and
    // only the mask loss shapes it.
    x = torch::cat({x, torch::sigmoid(mask.detach()).sub(0.5).unsqueeze(1)}, 1);
  }
  const auto f = backbone->forward(x).flatten(1);
  const auto r = rotation_branch->forward(f);
  const auto t = translation_branch->forward(f);
  PolicyOutput out{rotation_head->forward(r), translation_head->forward(t),
                   value_head->forward(torch::cat({r, t}, 1)).squeeze(1)};
  if (mask_head) out.mask = mask_head->forward(f).view({-1, mask_height_, mask_width_});
  if (segmenter) out.mask = mask;
  return out;
}

int mask_head_size(int state_size) { return std::max(state_size / 4, 1); }

torch::Tensor categorical_log_prob(const torch::Tensor& logits, const torch::Tensor& index) {
  return torch::log_softmax(logits, -1).gather(-1, index.unsqueeze(-1)).squeeze(-1);
}

torch::Tensor categorical_entropy(const torch::Tensor& logits) {
  const auto logp = torch::log_softmax(logits, -1);
  return -(logp.exp() * logp).sum(-1);
}

torch::Tensor slot_uniforms(uint64_t seed, int64_t first_slot, int64_t B, int64_t step, int64_t draws) {
  auto u = torch::empty({B, draws}, torch::kFloat64);
  auto a = u.accessor<double, 2>();
  for (int64_t b = 0; b < B; ++b) {
    const uint64_t stream = mix_seed(mix_seed(seed, uint64_t(first_slot + b)), uint64_t(step));
    for (int64_t j = 0; j < draws; ++j)  // the top 53 bits, centred in their interval: never 0 or 1
      a[b][j] = (double(mix_seed(stream, uint64_t(j)) >> 11) + 0.5) * 0x1.0p-53;
  }
  return u;
}

int64_t action_draws(bool discrete) { return discrete ? 2 : 2 * kContinuousActionSize; }

ActionSample sample_actions(const PolicyOutput& out, const torch::Tensor& log_std, bool discrete,
                            const torch::Tensor& uniforms) {
  torch::Tensor actions;
  if (discrete) {
    // The index whose CDF interval holds u: the count of CDF values below u (of the last, so
    // that rounding in the sum never leaves u above every value).
    auto pick = [&](const torch::Tensor& logits, int64_t column) {
      const auto cdf = torch::softmax(logits.to(torch::kFloat64), -1).cumsum(-1);
      const auto u = uniforms.select(1, column).unsqueeze(1) * cdf.select(1, -1).unsqueeze(1);
      return (cdf < u).sum(-1).clamp_max(logits.size(-1) - 1);
    };
    actions = torch::stack({pick(out.rotation, 0), pick(out.translation, 1)}, 1);
  } else {
    const auto mean = torch::cat({out.rotation, out.translation}, 1);
    const int64_t d = mean.size(1);
    const auto u1 = uniforms.narrow(1, 0, d), u2 = uniforms.narrow(1, d, d);
    const auto normal = (torch::sqrt(-2.0 * torch::log(u1)) * torch::cos(2 * M_PI * u2)).to(mean.scalar_type());
    actions = mean + torch::exp(log_std) * normal;
  }
  return {actions, log_prob(out, log_std, discrete, actions)};
}

torch::Tensor greedy_actions(const PolicyOutput& out, bool discrete) {
  if (discrete) return torch::stack({out.rotation.argmax(-1), out.translation.argmax(-1)}, 1);
  return torch::cat({out.rotation, out.translation}, 1);
}

torch::Tensor log_prob(const PolicyOutput& out, const torch::Tensor& log_std, bool discrete,
                       const torch::Tensor& actions) {
  if (discrete)
    return categorical_log_prob(out.rotation, actions.select(1, 0)) +
           categorical_log_prob(out.translation, actions.select(1, 1));
  return gaussian_log_prob(torch::cat({out.rotation, out.translation}, 1), log_std, actions);
}

torch::Tensor entropy(const PolicyOutput& out, const torch::Tensor& log_std, bool discrete) {
  if (discrete) return categorical_entropy(out.rotation) + categorical_entropy(out.translation);
  const auto per = 0.5 + 0.5 * std::log(2 * M_PI) + log_std;
  return per.sum().expand({out.value.size(0)});
}

ContinuousAction continuous_action(const float* a) {
  return {{1.0 + 0.05 * a[0], 0.05 * a[1], 0.05 * a[2], 0.05 * a[3]},
          {5.0 * a[4], 5.0 * a[5], 0.05 * a[6]}};
}

}  // namespace posefree
