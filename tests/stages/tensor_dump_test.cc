// TensorDumpNode's encodings (stages/common/tensor_dump_node.h): as is, float16, and the class
// argmax as uint8, per tensor or one for all; what a tensor's encoding does not fit fails the
// sample with the tensor's name; a bad number of encodings fails the graph at Open.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "core/graph_builder.h"
#include "core/graph_config.h"
#include "core/graph_runtime.h"
#include "core/npy_tensor.h"

namespace tbp {
namespace {

// A source of one sample, tensor "x" [3, 4, 5, 6] with the given layout, into a dump with the
// given options text.
RunResult RunDump(const std::string& dir, const std::string& layout, const std::string& dump_options) {
  const std::string text = R"pb(
    executor { num_threads: 1 }
    node { name: "source" node: "SyntheticTensorSource" output_stream: "TENSORS:raw"
      options { [type.googleapis.com/tbp.SyntheticTensorSourceOptions] {
        num_samples: 1 samples_per_scene: 1 shape: [3, 4, 5, 6] seed: 5 layout: ")pb" +
                           layout + R"pb(" } } }
    node { name: "dump" node: "TensorDumpNode" input_stream: "TENSORS:raw"
      options { [type.googleapis.com/tbp.TensorDumpOptions] { subdir: "" )pb" +
                           dump_options + R"pb( } } }
  )pb";
  auto config = ParseGraphText(text, "tensor_dump_test");
  EXPECT_TRUE(config.ok()) << config.status();
  auto graph = BuildGraph(*config);
  EXPECT_TRUE(graph.ok()) << graph.status();
  RunParams params;
  params.output_dir = dir;
  return RunGraph(*graph, params);
}

std::string Dir(const std::string& name) {
  const std::string dir = ::testing::TempDir() + "/tbp_dump_" + name + "_" + std::to_string(::getpid());
  std::filesystem::remove_all(dir);
  return dir;
}

at::Tensor Source() {
  at::Generator gen = at::detail::createCPUGenerator(5 * 7919);
  return at::randn({3, 4, 5, 6}, gen, at::kFloat);
}

const char* kToken = "synthetic-0-0";

TEST(TensorDumpEncoding, ArgmaxUint8AlongTheClassAxisAndFloat16) {
  const std::string dir = Dir("encodings");
  RunResult r = RunDump(dir, "TCXY",
                        R"(tensor: "x" file_name: "classes" tensor: "x" file_name: "half" )"
                        R"(encoding: [ARGMAX_UINT8, FLOAT16])");
  ASSERT_TRUE(r.status.ok()) << r.status;
  ASSERT_EQ(r.failed_count(), 0);
  auto classes = ReadNpy(dir + "/" + kToken + "/classes.npy");
  ASSERT_TRUE(classes.ok()) << classes.status();
  EXPECT_EQ(classes->scalar_type(), at::kByte);
  EXPECT_EQ(classes->sizes(), at::IntArrayRef({3, 5, 6}));
  EXPECT_TRUE(at::equal(*classes, Source().argmax(1).to(at::kByte)));
  auto half = ReadNpy(dir + "/" + kToken + "/half.npy");
  ASSERT_TRUE(half.ok()) << half.status();
  EXPECT_EQ(half->scalar_type(), at::kHalf);
  EXPECT_TRUE(at::equal(*half, Source().to(at::kHalf)));
  EXPECT_LE((half->to(at::kFloat) - Source()).abs().max().item<float>(),
            Source().abs().max().item<float>() / 2048 + 1e-7);
  EXPECT_EQ(std::filesystem::file_size(dir + "/" + kToken + "/classes.npy"), 128u + 3 * 5 * 6);
  EXPECT_EQ(std::filesystem::file_size(dir + "/" + kToken + "/half.npy"), 128u + 2 * 3 * 4 * 5 * 6);
}

TEST(TensorDumpEncoding, OneEncodingForEveryTensorAndNoneMeansAsIs) {
  const std::string all = Dir("all");
  ASSERT_TRUE(RunDump(all, "", "encoding: FLOAT16").status.ok());
  auto x = ReadNpy(all + "/" + kToken + "/x.npy");
  ASSERT_TRUE(x.ok()) << x.status();
  EXPECT_EQ(x->scalar_type(), at::kHalf);
  const std::string none = Dir("none");
  ASSERT_TRUE(RunDump(none, "", "").status.ok());
  auto y = ReadNpy(none + "/" + kToken + "/x.npy");
  ASSERT_TRUE(y.ok()) << y.status();
  EXPECT_TRUE(at::equal(*y, Source()));
}

TEST(TensorDumpEncoding, ArgmaxWithoutAClassAxisFailsTheSampleNamingTheTensor) {
  RunResult r = RunDump(Dir("no_class"), "TXYZ", R"(tensor: "x" encoding: ARGMAX_UINT8)");
  ASSERT_EQ(r.samples.size(), 1u);
  EXPECT_FALSE(r.samples[0].done);
  EXPECT_NE(r.samples[0].reason.find("tensor 'x' has layout 'TXYZ'"), std::string::npos) << r.samples[0].reason;
  EXPECT_NE(r.samples[0].reason.find("'C' (class) axis"), std::string::npos) << r.samples[0].reason;
}

TEST(TensorDumpEncoding, AnEncodingCountThatFitsNoTensorListFailsAtOpen) {
  RunResult r = RunDump(Dir("count"), "", R"(tensor: "x" encoding: [FLOAT16, FLOAT16])");
  EXPECT_FALSE(r.status.ok());
  EXPECT_NE(r.status.message().find("encoding needs one entry, or one per listed tensor (1), got 2"), std::string::npos)
      << r.status;
}

}  // namespace
}  // namespace tbp
