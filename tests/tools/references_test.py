"""scripts/check_references.py: the repository's comments and docs name only files that exist,
and the check fails on a tree whose text names a missing file or a design document that is not
in the repository, while patterns (temporal_<name>, *.pbtxt) pass."""
import unittest

from checker_fixture import ROOT, run_checker, write_tree

# A design document that is not in the repository, spelt so that this file itself does not
# mention it (the checker reads this file too).
FOREIGN_DOC = "DESIGN" + ".md"


def run(root):
    return run_checker("check_references.py", root)


def repo(files):
    return write_tree(files, git=True)


class ReferencesTest(unittest.TestCase):
    def test_repository_names_only_its_own_files(self):
        code, out = run(ROOT)
        self.assertEqual(code, 0, out)

    def test_missing_file_and_foreign_document_fail(self):
        code, out = run(repo({
            "core/node.h": f"// See core/gone.h and {FOREIGN_DOC}.\n",
            "docs/engine.md": "Nodes: core/node.h, configs/ablations/temporal_<name>.pbtxt, configs/*.pbtxt.\n",
        }))
        self.assertEqual(code, 1, out)
        self.assertIn("core/node.h:1: core/gone.h does not exist", out)
        self.assertIn(f"core/node.h:1: mentions {FOREIGN_DOC}, which is not in the repository", out)
        self.assertNotIn("docs/engine.md", out)


if __name__ == "__main__":
    unittest.main()
