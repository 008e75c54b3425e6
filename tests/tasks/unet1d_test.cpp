// The dm / cdm U-Net body (learn/src/unet1d.hpp): it reads x and writes its output through the
// task's sequence layout, so two layouts of the same variables give the same network.
#include "../../learn/src/unet1d.hpp"

#include <gtest/gtest.h>

#include "diffusolve/types.hpp"

namespace {

// Offset 1 (one scalar), 3 steps of 2 controls: interleaved (x[1 + 2 s + j]) or in blocks
// (x[1 + s + 3 j]).
ds::learn::SequenceIndex layout(bool blocks) {
  ds::learn::SequenceIndex idx;
  idx.steps = 3;
  idx.channels = 2;
  idx.scalars = {0};
  for (int s = 0; s < 3; ++s)
    for (int j = 0; j < 2; ++j) idx.seq.push_back(blocks ? 1 + s + 3 * j : 1 + 2 * s + j);
  return idx;
}

TEST(UNet1d, AnotherLayoutOfTheSameVariablesGivesTheSameOutputs) {
  torch::manual_seed(3);
  const auto a_idx = layout(false), b_idx = layout(true);
  ds::learn::UNet1d a(a_idx, 1, 8, std::vector<int>{1, 2}, 1, 16),
      b(b_idx, 1, 8, std::vector<int>{1, 2}, 1, 16);
  {
    torch::NoGradGuard no_grad;
    auto pb = b->named_parameters();
    for (const auto& p : a->named_parameters()) pb[p.key()].copy_(p.value());
  }
  const torch::Tensor xa = torch::randn({4, 7}), cond = torch::randn({4, 16});
  torch::Tensor xb = torch::zeros_like(xa);
  xb.select(1, 0).copy_(xa.select(1, 0));
  for (std::size_t i = 0; i < a_idx.seq.size(); ++i)
    xb.select(1, b_idx.seq[i]).copy_(xa.select(1, a_idx.seq[i]));
  const torch::Tensor oa = a->forward(xa, cond), ob = b->forward(xb, cond);
  ASSERT_EQ(oa.sizes(), (std::vector<std::int64_t>{4, 7}));
  EXPECT_TRUE(torch::allclose(oa.select(1, 0), ob.select(1, 0), 1e-5, 1e-6));
  for (std::size_t i = 0; i < a_idx.seq.size(); ++i)
    EXPECT_TRUE(torch::allclose(oa.select(1, a_idx.seq[i]), ob.select(1, b_idx.seq[i]), 1e-5, 1e-6))
        << "control " << i % 2 << " of step " << i / 2;
  // A different x gives a different output (the network is not constant).
  EXPECT_FALSE(torch::allclose(a->forward(xa + 1, cond), oa));
}

TEST(UNet1d, RetrievalReadsTwoCopiesAndOddLengthsJoin) {
  torch::manual_seed(4);
  ds::learn::SequenceIndex idx;  // 5 steps (5 -> 3 -> 2 -> 3 -> 5), one control, no scalar
  idx.steps = 5;
  idx.channels = 1;
  for (int s = 0; s < 5; ++s) idx.seq.push_back(s);
  ds::learn::UNet1d net(idx, 2, 4, std::vector<int>{1, 2, 2}, 2, 8);
  const torch::Tensor x = torch::randn({3, 10});
  const torch::Tensor out = net->forward(x, torch::randn({3, 8}));
  EXPECT_EQ(out.sizes(), (std::vector<std::int64_t>{3, 5}));
  EXPECT_TRUE(torch::isfinite(out).all().item<bool>());
  // The second copy (x_nn) reaches the output.
  torch::Tensor x2 = x.clone();
  x2.narrow(1, 5, 5).add_(1);
  EXPECT_FALSE(torch::allclose(net->forward(x2, torch::zeros({3, 8})),
                               net->forward(x, torch::zeros({3, 8}))));
}

TEST(UNet1d, MultipliersAreCheckedWithTheOptionsName) {
  EXPECT_EQ(ds::learn::parse_mults("1,2,4", "unet_mults"), (std::vector<int>{1, 2, 4}));
  for (const char* bad : {"", "1,,2", "0", "a", "1,2x", "1,2,3,4,5,6,7"}) {
    try {
      ds::learn::parse_mults(bad, "unet_mults");
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const ds::InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find("unet_mults '" + std::string(bad) + "'"),
                std::string::npos)
          << e.what();
    }
  }
}

}  // namespace
