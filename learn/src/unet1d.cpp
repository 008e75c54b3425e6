// The 1-D temporal U-Net denoiser body (see unet1d.hpp).
#include "unet1d.hpp"

#include <sstream>

#include "diffusolve/types.hpp"

namespace ds::learn {
namespace {

int groups_for(int channels) {
  for (int g : {8, 4, 2})
    if (channels % g == 0) return g;
  return 1;
}

torch::nn::GroupNorm group_norm(int channels) {
  return torch::nn::GroupNorm(torch::nn::GroupNormOptions(groups_for(channels), channels));
}

torch::nn::Conv1d conv(int cin, int cout, int kernel, int stride = 1) {
  return torch::nn::Conv1d(
      torch::nn::Conv1dOptions(cin, cout, kernel).stride(stride).padding(kernel / 2));
}

}  // namespace

std::vector<int> parse_mults(const std::string& text, const std::string& what) {
  std::vector<int> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    std::size_t used = 0;
    int v = 0;
    try {
      v = std::stoi(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != item.size() || v < 1 || v > 64)
      throw InvalidInput(what + " '" + text +
                         "': expected comma-separated channel multipliers 1..64, e.g. 1,2,4");
    out.push_back(v);
  }
  if (out.empty() || out.size() > 6)
    throw InvalidInput(what + " '" + text + "': expected 1 to 6 levels, e.g. 1,2,4");
  return out;
}

ResBlock1dImpl::ResBlock1dImpl(int cin, int cout, int cond_dim)
    : norm1(register_module("norm1", group_norm(cin))),
      norm2(register_module("norm2", group_norm(cout))),
      conv1(register_module("conv1", conv(cin, cout, 3))),
      conv2(register_module("conv2", conv(cout, cout, 3))),
      film(register_module("film", torch::nn::Linear(cond_dim, 2 * cout))) {
  if (cin != cout) skip = register_module("skip", conv(cin, cout, 1));
}

torch::Tensor ResBlock1dImpl::forward(const torch::Tensor& x, const torch::Tensor& cond) {
  auto z = conv1(torch::silu(norm1(x)));
  auto ss = film(torch::silu(cond)).unsqueeze(2).chunk(2, 1);  // (B, cout, 1) each
  z = norm2(z) * (1 + ss[0]) + ss[1];
  z = conv2(torch::silu(z));
  return (skip ? skip(x) : x) + z;
}

UNet1dImpl::UNet1dImpl(SequenceIndex idx, int inputs_, int width, std::vector<int> mults_,
                       int blocks, int cond_dim)
    : index(std::move(idx)), inputs(inputs_), mults(std::move(mults_)) {
  const int n = index.n(), C = index.channels, S = static_cast<int>(index.scalars.size());
  // Gather indices into x = [copy 0 | copy 1 ...]: the signal as (B, L, inputs * C) and the
  // scalars as (B, inputs * S).
  std::vector<std::int64_t> seq, sca;
  for (int s = 0; s < index.steps; ++s)
    for (int r = 0; r < inputs; ++r)
      for (int j = 0; j < C; ++j)
        seq.push_back(r * n + index.seq[static_cast<std::size_t>(s * C + j)]);
  for (int r = 0; r < inputs; ++r)
    for (std::int64_t i : index.scalars) sca.push_back(r * n + i);
  seq_in = register_buffer("seq_in", torch::tensor(seq, torch::kLong));
  scalar_in = register_buffer("scalar_in", torch::tensor(sca, torch::kLong));
  // The output is [scalars, signal in seq order]; order_out[i] is where x_i is in it.
  std::vector<std::int64_t> order(static_cast<std::size_t>(n));
  for (std::size_t i = 0; i < index.scalars.size(); ++i)
    order[static_cast<std::size_t>(index.scalars[i])] = static_cast<std::int64_t>(i);
  for (std::size_t i = 0; i < index.seq.size(); ++i)
    order[static_cast<std::size_t>(index.seq[i])] = static_cast<std::int64_t>(S + i);
  order_out = register_buffer("order_out", torch::tensor(order, torch::kLong));
  if (S > 0)
    scalar_embed = register_module("scalar_embed", torch::nn::Linear(inputs * S, cond_dim));

  down = register_module("down", torch::nn::ModuleList());
  downsample = register_module("downsample", torch::nn::ModuleList());
  mid = register_module("mid", torch::nn::ModuleList());
  up = register_module("up", torch::nn::ModuleList());
  upsample = register_module("upsample", torch::nn::ModuleList());
  conv_in = register_module("conv_in", conv(inputs * C, width, 3));
  const int levels = static_cast<int>(mults.size());
  int ch = width;
  std::vector<int> level_ch;
  for (int l = 0; l < levels; ++l) {
    const int out = width * mults[static_cast<std::size_t>(l)];
    for (int b = 0; b < blocks; ++b) {
      down->push_back(ResBlock1d(b == 0 ? ch : out, out, cond_dim));
    }
    ch = out;
    level_ch.push_back(out);
    if (l + 1 < levels) downsample->push_back(conv(out, out, 3, 2));
  }
  mid->push_back(ResBlock1d(ch, ch, cond_dim));
  mid->push_back(ResBlock1d(ch, ch, cond_dim));
  for (int l = levels - 1; l >= 0; --l) {
    const int lc = level_ch[static_cast<std::size_t>(l)];
    if (l + 1 < levels) upsample->push_back(conv(ch, lc, 3));  // after nearest upsampling
    for (int b = 0; b < blocks; ++b) up->push_back(ResBlock1d(b == 0 ? 2 * lc : lc, lc, cond_dim));
    ch = lc;
  }
  norm_out = register_module("norm_out", group_norm(width));
  conv_out = register_module("conv_out", conv(width, C, 3));
  if (S > 0) {
    head1 = register_module("head1", torch::nn::Linear(level_ch.back() + cond_dim, cond_dim));
    head2 = register_module("head2", torch::nn::Linear(cond_dim, S));
  }
}

torch::Tensor UNet1dImpl::forward(const torch::Tensor& x, const torch::Tensor& cond_in) {
  const std::int64_t B = x.size(0), L = index.steps, C = index.channels;
  const int levels = static_cast<int>(mults.size());
  const int blocks = static_cast<int>(down->size()) / levels;
  torch::Tensor cond = cond_in;
  if (scalar_embed) cond = cond + scalar_embed(x.index_select(1, scalar_in));
  torch::Tensor h =
      conv_in(x.index_select(1, seq_in).view({B, L, -1}).transpose(1, 2).contiguous());
  std::vector<torch::Tensor> skips;
  std::size_t k = 0;
  for (int l = 0; l < levels; ++l) {
    for (int b = 0; b < blocks; ++b) h = down[k++]->as<ResBlock1d>()->forward(h, cond);
    skips.push_back(h);
    if (l + 1 < levels)
      h = downsample[static_cast<std::size_t>(l)]->as<torch::nn::Conv1d>()->forward(h);
  }
  for (const auto& m : *mid) h = m->as<ResBlock1d>()->forward(h, cond);
  const torch::Tensor pooled = h.mean(2);
  k = 0;
  std::size_t u = 0;
  for (int l = levels - 1; l >= 0; --l) {
    const torch::Tensor& s = skips[static_cast<std::size_t>(l)];
    if (l + 1 < levels) {
      h = torch::nn::functional::interpolate(h, torch::nn::functional::InterpolateFuncOptions()
                                                    .size(std::vector<std::int64_t>{s.size(2)})
                                                    .mode(torch::kNearest));
      h = upsample[u++]->as<torch::nn::Conv1d>()->forward(h);
    }
    h = torch::cat({h, s}, 1);
    for (int b = 0; b < blocks; ++b) h = up[k++]->as<ResBlock1d>()->forward(h, cond);
  }
  // (B, C, L) -> (B, L * C) in seq order; with the scalars in front, x's layout by `order_out`.
  torch::Tensor out = conv_out(torch::silu(norm_out(h))).transpose(1, 2).reshape({B, L * C});
  if (head1) out = torch::cat({head2(torch::silu(head1(torch::cat({pooled, cond}, 1)))), out}, 1);
  return out.index_select(1, order_out);
}

}  // namespace ds::learn
