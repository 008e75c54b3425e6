// A 1-D temporal U-Net over a task's control sequence, the sequence-aware body of the dm / cdm
// denoiser (option net=unet, issue 40). Internal to learn/src/diffusion.cpp: it includes
// <torch/torch.h>, so it stays out of every public header.
//
// The decision vector x (B, n) is read through the task's sequence layout (TaskSpec::sequence_*):
// the controls become a (B, C, L) signal of C channels over L steps, the other variables
// (final time, coast times: the "scalars") a (B, S) vector. The scalars and the conditioning
// embedding (noise level + condition y, built by the caller) modulate every residual block by
// FiLM; the signal runs through `mults.size()` levels of `blocks` residual blocks each, halved
// in length between levels and joined by skip connections on the way up. The output has the
// input's layout: the signal's C channels scattered back to their x indices, the scalars from
// a small MLP head on the pooled bottleneck and the conditioning.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <string>
#include <vector>

namespace ds::learn {

/// Where a sequence layout puts each variable: `seq[s * channels + j]` is the x index of
/// control j of step s, `scalars` the indices of the other variables (x[0 .. offset)).
struct SequenceIndex {
  int steps = 0, channels = 0;
  std::vector<std::int64_t> seq, scalars;
  int n() const { return static_cast<int>(seq.size() + scalars.size()); }
};

/// A residual block over (B, ch, L): GroupNorm, SiLU, conv 3, FiLM by the conditioning, GroupNorm,
/// SiLU, conv 3, plus a 1x1 skip when the channel count changes.
struct ResBlock1dImpl : torch::nn::Module {
  ResBlock1dImpl(int cin, int cout, int cond_dim);
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& cond);
  torch::nn::GroupNorm norm1{nullptr}, norm2{nullptr};
  torch::nn::Conv1d conv1{nullptr}, conv2{nullptr}, skip{nullptr};
  torch::nn::Linear film{nullptr};
};
TORCH_MODULE(ResBlock1d);

struct UNet1dImpl : torch::nn::Module {
  /// `inputs` copies of the layout are read from x (2 for a retrieval model: [x_t, x_nn]);
  /// `width` channels at the first level, times mults[l] at level l; cond_dim: the width of
  /// the conditioning vector given to forward().
  UNet1dImpl(SequenceIndex index, int inputs, int width, std::vector<int> mults, int blocks,
             int cond_dim);
  /// x (B, inputs * n), cond (B, cond_dim) -> (B, n) in x's layout.
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& cond);

  SequenceIndex index;
  int inputs = 1;
  std::vector<int> mults;
  torch::Tensor seq_in, scalar_in;  // buffers: gather indices of the inputs' copies
  torch::Tensor order_out;          // buffer: x_i's position in [scalars, signal]
  torch::nn::Linear scalar_embed{nullptr}, head1{nullptr}, head2{nullptr};
  torch::nn::Conv1d conv_in{nullptr}, conv_out{nullptr};
  torch::nn::GroupNorm norm_out{nullptr};
  torch::nn::ModuleList down{nullptr}, downsample{nullptr}, mid{nullptr}, up{nullptr},
      upsample{nullptr};
};
TORCH_MODULE(UNet1d);

/// "1,2,4" -> {1, 2, 4}; throws ds::InvalidInput naming `what` unless every entry is a
/// positive integer.
std::vector<int> parse_mults(const std::string& text, const std::string& what);

}  // namespace ds::learn
