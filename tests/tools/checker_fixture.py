"""What the tests of the repository checkers (scripts/check_*.py) share: running a checker on a
folder, and writing a small fake tree for it to judge."""
import os
import subprocess
import sys
import tempfile

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))


def run_checker(name, root):
    """Runs scripts/<name> on `root`; returns (exit code, everything it printed)."""
    p = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", name), root], capture_output=True, text=True)
    return p.returncode, p.stdout + p.stderr


def write_tree(files, git=False):
    """A temporary folder holding `files` ({relative path: text}); with git, a repository with
    every file added (the checkers that list files through git need one)."""
    root = tempfile.mkdtemp()
    for path, text in files.items():
        full = os.path.join(root, path)
        os.makedirs(os.path.dirname(full), exist_ok=True)
        with open(full, "w") as f:
            f.write(text)
    if git:
        subprocess.run(["git", "init", "-q", root], check=True)
        subprocess.run(["git", "-C", root, "add", "."], check=True)
    return root
