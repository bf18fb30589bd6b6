"""scripts/check_references.py: the repository's comments and docs name only files that exist,
and the check fails on a tree whose text names a missing file or a design document that is not
in the repository, while patterns (temporal_<name>, *.pbtxt) pass."""
import os
import subprocess
import sys
import tempfile
import unittest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
CHECK = os.path.join(ROOT, "scripts", "check_references.py")


def run(root):
    p = subprocess.run([sys.executable, CHECK, root], capture_output=True, text=True)
    return p.returncode, p.stdout + p.stderr


def repo(files):
    root = tempfile.mkdtemp()
    for path, text in files.items():
        full = os.path.join(root, path)
        os.makedirs(os.path.dirname(full), exist_ok=True)
        with open(full, "w") as f:
            f.write(text)
    subprocess.run(["git", "init", "-q", root], check=True)
    subprocess.run(["git", "-C", root, "add", "."], check=True)
    return root


class ReferencesTest(unittest.TestCase):
    def test_repository_names_only_its_own_files(self):
        code, out = run(ROOT)
        self.assertEqual(code, 0, out)

    def test_missing_file_and_foreign_document_fail(self):
        code, out = run(repo({
            "core/node.h": "// See core/gone.h and DESIGN.md.\n",
            "docs/engine.md": "Nodes: core/node.h, configs/ablations/temporal_<name>.pbtxt, configs/*.pbtxt.\n",
        }))
        self.assertEqual(code, 1, out)
        self.assertIn("core/node.h:1: core/gone.h does not exist", out)
        self.assertIn("core/node.h:1: mentions DESIGN.md, which is not in the repository", out)
        self.assertNotIn("docs/engine.md", out)


if __name__ == "__main__":
    unittest.main()
