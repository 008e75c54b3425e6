// Generator plugin "cvae-lstm": the CVAE-LSTM baseline (Li et al. 2023); see
// learn/include/diffusolve/learn/cvae_lstm_generator.hpp.
#include "diffusolve/learn/cvae_lstm_generator.hpp"
#include "diffusolve/plugin.hpp"

namespace {
class CvaeLstm final : public ds::learn::CvaeLstmGenerator {};
}  // namespace

DS_GENERATOR_PLUGIN(CvaeLstm, "cvae-lstm",
                    "CVAE (mixture prior) + LSTM baseline of Li et al. 2023, LibTorch")
