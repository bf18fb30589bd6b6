"""scripts/check_layout.py: the repository obeys docs/layout.md's rules, and each rule really
fails on a tree that breaks it (an upward include, a folder cycle, a torch-free file that
reaches LibTorch through a project header, an include of a missing file, a file over 500 lines,
an upward link, a test-only library linked by tbp, CUDA-only code outside the CUDA compile
check, a model tensor factory that names no device),
and functions over 80 lines are reported by name and length without failing."""
import unittest

from checker_fixture import ROOT, run_checker, write_tree



def run(root):
    return run_checker("check_layout.py", root)


class LayoutTest(unittest.TestCase):
    def test_repository_obeys_the_rules(self):
        code, out = run(ROOT)
        self.assertEqual(code, 0, out)
        self.assertIn(" 0 problems", out)

    def test_a_clean_tree_passes(self):
        code, out = run(write_tree({
            "core/status.h": "#pragma once\n",
            "geometry/rigid.h": '#include "core/status.h"\n',
            "stages/heads/heads_node.h": '#include "model/heads/bev_decoder.h"\n',
            "model/heads/bev_decoder.h": '#include "stages/heads/heads_options.pb.h"\n#include <torch/torch.h>\n',
        }))
        self.assertEqual(code, 0, out)

    def test_upward_include_fails_naming_both_parts(self):
        code, out = run(write_tree({
            "stages/heads/heads_node.h": "#pragma once\n",
            "model/heads/bev_decoder.h": '#include "stages/heads/heads_node.h"\n',
        }))
        self.assertEqual(code, 1, out)
        self.assertIn("model/heads/bev_decoder.h: model/ may not include stages/", out)

    def test_folder_cycle_fails(self):
        code, out = run(write_tree({
            "model/a/x.h": '#include "model/b/y.h"\n',
            "model/b/y.h": '#include "model/a/z.h"\n',
            "model/a/z.h": "#pragma once\n",
        }))
        self.assertEqual(code, 1, out)
        self.assertIn("folder cycle: model/a -> model/b -> model/a", out)

    def test_torch_reached_through_a_project_header_fails(self):
        code, out = run(write_tree({
            "data/nuscenes/database.h": '#include "geometry/matrix_tensor.h"\n',
            "geometry/matrix_tensor.h": "#include <ATen/core/Tensor.h>\n",
        }))
        self.assertEqual(code, 1, out)
        self.assertIn("data/nuscenes/database.h: torch-free, but reaches LibTorch: data/nuscenes/database.h -> "
                      "geometry/matrix_tensor.h -> ATen/core/Tensor.h", out)

    def test_missing_include_fails(self):
        code, out = run(write_tree({"core/node.h": '#include "core/gone.h"\n'}))
        self.assertEqual(code, 1, out)
        self.assertIn('core/node.h: includes "core/gone.h", which does not exist', out)

    def test_a_file_over_500_lines_fails(self):
        code, out = run(write_tree({"core/long.cc": "int x;\n" * 501}))
        self.assertEqual(code, 1, out)
        self.assertIn("core/long.cc: 501 lines, over 500; split it", out)
        code, out = run(write_tree({"train/trainer.cc": "int x;\n" * 500}))
        self.assertEqual(code, 0, out)

    def test_an_upward_link_fails_naming_both_targets(self):
        code, out = run(write_tree({
            "model/CMakeLists.txt": "add_library(tbp_model SHARED m.cc)\n"
                                    "target_link_libraries(tbp_model PUBLIC torch tbp_stages tbp_options)\n",
            "stages/CMakeLists.txt": "add_library(tbp_stages SHARED s.cc)\nadd_library(tbp_options SHARED o.cc)\n",
        }))
        self.assertEqual(code, 1, out)
        self.assertIn("model/CMakeLists.txt: tbp_model (model/) may not link tbp_stages (stages/)", out)
        self.assertNotIn("tbp_options (stages/)", out)  # the options library is the exception

    def test_a_plugin_that_links_an_app_library_fails(self):
        code, out = run(write_tree({
            "plugins/x/CMakeLists.txt": "tbp_add_plugin(tbp_temporal_x SOURCES p.cc LIBS tbp_train)\n",
            "train/CMakeLists.txt": "add_library(tbp_train SHARED t.cc)\n",
        }))
        self.assertEqual(code, 1, out)
        self.assertIn("tbp_temporal_x (plugins/) may not link tbp_train (train/)", out)

    def test_only_tests_bench_and_its_folder_link_a_test_only_library(self):
        tree = {
            "stages/CMakeLists.txt": "add_library(tbp_demo_nodes SHARED d.cc)  # the demo\n"
                                     "set_target_properties(tbp_demo_nodes PROPERTIES TBP_NOT_INSTALLED ON)\n"
                                     "tbp_add_plugin(tbp_demo SOURCES p.cc LIBS tbp_demo_nodes)\n",
            "bench/CMakeLists.txt": "add_executable(tbp_bench_graph g.cc)\n"
                                    "target_link_libraries(tbp_bench_graph PRIVATE tbp_demo_nodes)\n",
        }
        code, out = run(write_tree(tree))
        self.assertEqual(code, 0, out)
        tree["apps/CMakeLists.txt"] = "add_executable(tbp main.cc)\ntarget_link_libraries(tbp PRIVATE tbp_demo_nodes)\n"
        code, out = run(write_tree(tree))
        self.assertEqual(code, 1, out)
        self.assertIn("apps/CMakeLists.txt: tbp links tbp_demo_nodes, a test-only library (TBP_NOT_INSTALLED)", out)

    def test_cuda_only_code_outside_the_compile_check_fails(self):
        tree = {
            "model/attention/kernel.cu": "__global__ void K() {}\n",
            "model/attention/dispatch.cc": "#ifdef TBP_WITH_CUDA\nint x;\n#endif\n",
            "core/backend.cc": '#include "core/torch_compat.h"\n',
            "core/torch_compat.h": "#pragma once\n",
            "core/plain.cc": "int y;\n",
        }
        code, out = run(write_tree(tree))
        self.assertEqual(code, 1, out)
        for unit in ("model/attention/kernel.cu", "model/attention/dispatch.cc", "core/backend.cc"):
            self.assertIn(f"{unit}: has CUDA-configuration code", out)
        self.assertNotIn("core/plain.cc", out)
        tree["model/attention/CMakeLists.txt"] = "tbp_cuda_check_sources(\n  kernel.cu dispatch.cc)\n"
        tree["core/CMakeLists.txt"] = "# tbp_cuda_check_sources(plain.cc)\ntbp_cuda_check_sources(backend.cc)\n"
        code, out = run(write_tree(tree))
        self.assertEqual(code, 0, out)

    def test_a_model_factory_without_options_fails_unless_marked_host(self):
        tree = {
            "model/heads/head.cc": (
                "at::Tensor Bias(const at::Tensor& x, const Config& options) {\n"
                "  at::Tensor b = torch::zeros({options.rows, 2});\n"  # a config struct, not options
                "  at::Tensor c = at::arange(\n"
                "      x.size(0),\n"
                "      x.options().dtype(at::kLong));\n"  # multi-line, with options
                "  // host: filled through an accessor, moved below\n"
                "  at::Tensor d = torch::empty({4},\n"
                "                              torch::kLong);\n"
                "  at::Tensor e = torch::eye(3);  // host: an init value\n"
                "  TORCH_CHECK(ok, \"torch::ones( in a message\");  // torch::ones(2) in a comment\n"
                "  return b + c + d + e;\n"
                "}\n"),
            "tests/heads/head_test.cc": "at::Tensor t = torch::ones({2});\n",
        }
        code, out = run(write_tree(tree))
        self.assertEqual(code, 1, out)
        self.assertIn("model/heads/head.cc:2: torch::zeros(...) makes a tensor on the CPU whatever its input's device; "
                      "pass the input's options, or mark it `// host: why`", out)
        self.assertEqual(out.count("makes a tensor on the CPU"), 1, out)
        tree["model/heads/head.cc"] = tree["model/heads/head.cc"].replace(
            "  at::Tensor b =", "  // host: a bias table, moved with the module\n  at::Tensor b =")
        code, out = run(write_tree(tree))
        self.assertEqual(code, 0, out)

    def test_functions_over_80_lines_are_reported_with_name_and_length(self):
        body = "  x_ += 1;  // { a brace in a comment\n" * 83
        code, out = run(write_tree({"core/f.cc": (
            "#define TBP_INLINE inline __attribute__((always_inline))\n"
            "namespace tbp {\n"
            "const auto kTwice = [](int v) { return 2 * v; };\n"
            "Foo::Foo(int a) : x_{a}, name_(\"}\") {\n" + body + "}\n"
            "int Short() { if (true) { return 1; } return 0; }\n"
            "}  // namespace tbp\n")}))
        self.assertEqual(code, 0, out)
        self.assertIn("layout: report: function over 80 lines: core/f.cc:4: Foo::Foo is 85 lines", out)
        self.assertNotIn("Short", out)
        self.assertNotIn("kTwice", out)
        self.assertIn("1 functions over 80 lines, 0 problems", out)


if __name__ == "__main__":
    unittest.main()
