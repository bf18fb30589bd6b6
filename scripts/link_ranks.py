"""The layout rules over link dependencies (check_layout.py rules 6 and 7).

Every CMakeLists.txt under a ranked part is read for the project targets it defines
(add_library, add_executable, tbp_add_plugin) and what they link (target_link_libraries, a
plugin's LIBS and the TBP_PLUGIN_LINK every tree plugin links, cmake/TbpHelpers.cmake). A
target's part is its CMakeLists' top folder.
  6. A target of part r links only project libraries of parts of rank <= r: the link graph
     follows the include rule, so a library cannot reach a part above it through a link either.
     The same exception: anything may link libtbp_options (every node's options messages).
  7. A library marked TBP_NOT_INSTALLED (the demo and test nodes) is linked only from tests/,
     bench/ or its own folder: tbp and everything installed stay without it.
tests/ and examples/ may link anything.
"""
import os
import re

_DEFINE = re.compile(r"\b(add_library|add_executable|tbp_add_plugin)\(\s*([A-Za-z0-9_]+)")
_LINK = re.compile(r"\btarget_link_libraries\(\s*([A-Za-z0-9_]+)([^)]*)\)", re.S)
_PLUGIN = re.compile(r"\btbp_add_plugin\(\s*([A-Za-z0-9_]+)([^)]*)\)", re.S)
_NOT_INSTALLED = re.compile(r"\bset_target_properties\(\s*([A-Za-z0-9_]+)[^)]*\bTBP_NOT_INSTALLED\s+ON", re.S)
_PLUGIN_LINK = re.compile(r"\bset\(TBP_PLUGIN_LINK\s+([^)]*)\)")
OPTIONS_LIBRARY = "tbp_options"
_KEYWORDS = {"PUBLIC", "PRIVATE", "INTERFACE", "LIBS", "SOURCES", "PROTOS"}


def _strip_comments(text):
    return "\n".join(line.split("#", 1)[0] for line in text.splitlines())


def _cmake_files(root, parts):
    for part in parts:
        for folder, _, names in os.walk(os.path.join(root, part)):
            if "CMakeLists.txt" in names:
                path = os.path.join(folder, "CMakeLists.txt")
                with open(path, encoding="utf-8") as f:
                    yield os.path.relpath(path, root), _strip_comments(f.read())


def _plugin_link(root):
    path = os.path.join(root, "cmake", "TbpHelpers.cmake")
    if not os.path.exists(path):
        return []
    with open(path, encoding="utf-8") as f:
        found = _PLUGIN_LINK.search(_strip_comments(f.read()))
    return found.group(1).split() if found else []


def link_problems(root, part_ranks, exempt=("tests", "examples")):
    """(problems, number of project links checked)."""
    files = list(_cmake_files(root, part_ranks))
    part_of, folder_of, not_installed = {}, {}, set()
    for path, text in files:
        for _, name in _DEFINE.findall(text):
            part_of[name] = path.split("/")[0]
            folder_of[name] = os.path.dirname(path)
        not_installed.update(_NOT_INSTALLED.findall(text))
    links = []  # (cmake file, target, library)
    plugin_link = _plugin_link(root)
    for path, text in files:
        for target, body in _LINK.findall(text):
            links += [(path, target, lib) for lib in body.split() if lib not in _KEYWORDS]
        for target, body in _PLUGIN.findall(text):
            words = body.split()
            libs = words[words.index("LIBS") + 1:] if "LIBS" in words else []
            libs = [w for w in libs if w not in _KEYWORDS]
            links += [(path, target, lib) for lib in plugin_link + libs]
    problems, checked = [], 0
    for path, target, lib in links:
        if lib not in part_of or target not in part_of or part_of[target] in exempt:
            continue
        checked += 1
        mine, theirs = part_of[target], part_of[lib]
        if part_ranks[theirs] > part_ranks[mine] and lib != OPTIONS_LIBRARY:
            problems.append(f"{path}: {target} ({mine}/) may not link {lib} ({theirs}/): {theirs}/ is above "
                            f"{mine}/ in docs/layout.md")
        if lib in not_installed and mine not in ("tests", "bench") and folder_of[target] != folder_of[lib]:
            problems.append(f"{path}: {target} links {lib}, a test-only library (TBP_NOT_INSTALLED): only "
                            f"tests/, bench/ and {folder_of[lib]}/ may")
    return problems, checked
