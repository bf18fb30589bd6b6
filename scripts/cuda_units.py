"""Rule 8 of check_layout.py: the CUDA configuration's own code is in its compile check.

Every .cu file, and every .cc file with a TBP_WITH_CUDA branch or the LibTorch compatibility
header (core/torch_compat.h), must be named in a tbp_cuda_check_sources(...) call of its own
folder's CMakeLists.txt: CI compiles those units in the CUDA configuration on every change
(cmake/TbpCuda.cmake), so a branch that only the CUDA build reads cannot rot unseen.
"""
import os
import re

CHECK_CALL = re.compile(r"tbp_cuda_check_sources\(([^)]*)\)", re.S)
BRANCH = re.compile(r'TBP_WITH_CUDA|#\s*include\s*"core/torch_compat\.h"')


def listed_sources(root, folder):
    cmake = os.path.join(root, folder, "CMakeLists.txt")
    if not os.path.exists(cmake):
        return set()
    with open(cmake, encoding="utf-8") as f:
        text = re.sub(r"#.*", "", f.read())
    names = set()
    for call in CHECK_CALL.findall(text):
        names.update(os.path.normpath(os.path.join(folder, n)) for n in call.split())
    return names


def needs_check(root, path):
    if path.endswith(".cu"):
        return True
    if not path.endswith(".cc"):
        return False
    with open(os.path.join(root, path), encoding="utf-8") as f:
        return BRANCH.search(f.read()) is not None


def unchecked_cuda_units(root, files):
    """The problems: units with CUDA-only code that no tbp_cuda_check_sources() names."""
    problems = []
    listed = {}
    for path in files:
        if not needs_check(root, path):
            continue
        folder = os.path.dirname(path)
        if folder not in listed:
            listed[folder] = listed_sources(root, folder)
        if os.path.normpath(path) not in listed[folder]:
            problems.append(f"{path}: has CUDA-configuration code (a .cu file, TBP_WITH_CUDA or core/torch_compat.h) "
                            f"but {folder}/CMakeLists.txt does not name it in tbp_cuda_check_sources()")
    return problems
