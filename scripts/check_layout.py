#!/usr/bin/env python3
"""Checks the source layout's dependency rules (docs/layout.md) over every #include.

  check_layout.py [repo root]      exit 0 when every rule holds; else prints each broken one

Rules:
  1. Parts are ranked from the bottom up; a file may include only its own part or parts
     below it. Exception: any part may include a node's options header,
     stages/<node>/<name>_options.pb.h (the configs' schema, which also configures modules).
  2. No cycles between folders (a folder is a file's directory), outside the exception above.
  3. The torch-free libraries include nothing that reaches LibTorch (torch/, ATen/, c10/),
     directly or through the project's own headers.
  4. Every project include names a file that exists (in the tree, or generated: *.pb.h and
     tbp_build_config.h).
  5. No file over 500 lines (scripts/unit_sizes.py); functions over 80 lines are reported, not
     failed.
  6. A library or program links only libraries of its own part or parts below it (the options
     library excepted, as in rule 1), read from the CMakeLists.txt files (scripts/link_ranks.py).
  7. The test-only libraries (TBP_NOT_INSTALLED: the demo and test nodes) are linked only by
     tests/, bench/ and their own folder's plugin.
  8. Every .cu file, and every .cc file with a TBP_WITH_CUDA branch or core/torch_compat.h, is
     in the CUDA compile check: named by tbp_cuda_check_sources() in its folder's CMakeLists.txt
     (scripts/cuda_units.py).
  9. In model/ and plugins/, every torch factory call (torch::zeros, at::arange, ...) names its
     options or device, or is marked `// host: why` (scripts/device_factories.py).
tests/ and examples/ may include anything and are not measured.
"""
import os
import re
import sys

import cuda_units
import device_factories
import link_ranks
import unit_sizes

# Bottom up. proto/ is core's (the messages every part exchanges).
PART_RANKS = {
    "core": 0, "proto": 0,
    "geometry": 1,
    "model": 2,
    "data": 3,
    "eval": 4,
    "stages": 5,
    "plugins": 6,
    "train": 7,
    "apps": 8,
    "bench": 9,
}
EXEMPT = ("tests/", "examples/")
OPTIONS_HEADER = re.compile(r"^stages/[a-z_0-9]+/[a-z_0-9]+_options\.pb\.h$")
TORCH_FREE = ("data/nuscenes/", "data/synthetic/", "data/labels/", "data/images/image_file.", "geometry/rigid.", "geometry/bev_grid.h",
              "core/status.", "core/npy.", "core/contract.", "core/port_types.", "core/registry.", "core/plugin_api.h",
              "core/plugin_loader.", "core/graph_config.", "core/old_config_fields.", "core/node_lookup.", "core/distributed/launch_environment.",
              "eval/metrics/bev_metrics.")
# In a torch-free folder, the files that are its LibTorch side (their own library).
TORCH_SIDE = ("data/labels/bev_warp.", "data/labels/label_tensors.")
TORCH_HEADER = re.compile(r"^(torch|ATen|c10)/")
INCLUDE = re.compile(r'^\s*#\s*include\s*([<"])([^>"]+)[>"]', re.M)


def sources(root):
    for part in PART_RANKS:
        top = os.path.join(root, part)
        for folder, _, names in os.walk(top):
            for name in names:
                if name.endswith((".h", ".cc", ".cu")):
                    yield os.path.relpath(os.path.join(folder, name), root)


def includes(root, path):
    with open(os.path.join(root, path), encoding="utf-8") as f:
        return [(kind == '"', name) for kind, name in INCLUDE.findall(f.read())]


def generated(name):
    return name.endswith(".pb.h") or name == "tbp_build_config.h"


def find_cycle(graph):
    state = {}
    stack = []

    def visit(node):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                cycle = visit(nxt)
                if cycle:
                    return cycle
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node)
            if cycle:
                return cycle
    return None


def main():
    root = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), ".."))
    problems = []
    files = sorted(sources(root))
    project_includes = {}
    folder_graph = {}
    for path in files:
        part = path.split("/")[0]
        quoted = [name for is_quoted, name in includes(root, path) if is_quoted]
        project_includes[path] = quoted
        for name in quoted:
            if "/" not in name:
                if not generated(name) and not os.path.exists(os.path.join(root, os.path.dirname(path), name)):
                    problems.append(f"{path}: includes \"{name}\", which does not exist")
                continue
            target_part = name.split("/")[0]
            if not generated(name) and not os.path.exists(os.path.join(root, name)):
                problems.append(f"{path}: includes \"{name}\", which does not exist")
            if OPTIONS_HEADER.match(name):
                continue
            if target_part in PART_RANKS and PART_RANKS[target_part] > PART_RANKS[part]:
                problems.append(f"{path}: {part}/ may not include {target_part}/ (\"{name}\"): "
                                f"{target_part}/ is above {part}/ in docs/layout.md")
            here, there = os.path.dirname(path), os.path.dirname(name)
            if here != there and not generated(name):
                folder_graph.setdefault(here, set()).add(there)
    cycle = find_cycle(folder_graph)
    if cycle:
        problems.append("folder cycle: " + " -> ".join(cycle))

    # 3. Torch-free: the closure of the project's headers from each torch-free file.
    def reaches_torch(path, seen):
        if path in seen:
            return None
        seen.add(path)
        full = os.path.join(root, path)
        if not os.path.exists(full):
            return None
        for is_quoted, name in includes(root, path):
            if TORCH_HEADER.match(name):
                return [path, name]
            if is_quoted and "/" in name and not generated(name):
                chain = reaches_torch(name, seen)
                if chain:
                    return [path] + chain
        return None

    for path in files:
        if path.startswith(TORCH_FREE) and not path.startswith(TORCH_SIDE):
            chain = reaches_torch(path, set())
            if chain:
                problems.append(f"{path}: torch-free, but reaches LibTorch: " + " -> ".join(chain))

    # 6 and 7. Links.
    link_issues, links_checked = link_ranks.link_problems(root, PART_RANKS)
    problems += link_issues

    # 8. The CUDA configuration's own code is compiled by CI.
    problems += cuda_units.unchecked_cuda_units(root, files)

    # 9. The model's tensors are made on their input's device.
    problems += device_factories.host_factory_calls(root, files)

    # 5. Units a reader can hold.
    problems += unit_sizes.long_files(root, files)
    long_functions = unit_sizes.long_functions(root, files)

    for p in problems:
        print("layout: " + p)
    for f in long_functions:
        print(f"layout: report: function over {unit_sizes.MAX_FUNCTION_LINES} lines: {f}")
    print(f"layout: {len(files)} files, {sum(len(v) for v in project_includes.values())} project includes, "
          f"{links_checked} project links, "
          f"{len(long_functions)} functions over {unit_sizes.MAX_FUNCTION_LINES} lines, {len(problems)} problems")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
