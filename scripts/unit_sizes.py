"""Sizes of the units a reader must hold: files and function bodies (check_layout.py rule 5).

A file over MAX_FILE_LINES is a problem. A function over MAX_FUNCTION_LINES is reported, not
failed. Functions are found by scanning braces after
comments and string literals are blanked: a '{' that follows a ')' (optionally `const`,
`override`, `noexcept`, a trailing return type or an initializer list) at namespace or class
scope opens a body, which runs to its matching '}'. Lambdas and blocks inside a body count
towards that body.
"""
import os
import re

MAX_FILE_LINES = 500
MAX_FUNCTION_LINES = 80
_CONTROL = re.compile(r"\b(if|for|while|switch|catch|do|else)\b\s*(\(|\{|$)")
_SCOPE = re.compile(r"\b(namespace|class|struct|union|enum)\b")


def _blank_strings_and_comments(text):
    """The text with comments, string and character literals replaced by spaces (newlines kept)."""
    out = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:j]))
            i = j
        elif text.startswith('R"', i):
            k = text.find("(", i)
            delim = ")" + text[i + 2:k] + '"'
            j = text.find(delim, k)
            j = n if j < 0 else j + len(delim)
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:j]))
            i = j
        elif c in "\"'":
            j = i + 1
            while j < n and text[j] != c:
                j += 2 if text[j] == "\\" else 1
            out.append(" " * (min(j + 1, n) - i))
            i = j + 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def _function_name(header):
    """The qualified name before the parameter list of a function header, e.g. Execution::Run."""
    header = re.sub(r"__attribute__\s*\(\(.*?\)\)\)?", " ", header)
    m = re.search(r"([~\w:]+(?:<[^()]*>)?)\s*\(", header)  # the first call-like name: the function's
    return m.group(1) if m else "?"


def functions(text):
    """(name, first line, line count) of every function body at namespace or class scope."""
    code = _blank_strings_and_comments(text)
    # Preprocessor lines (and their continuations) are no part of any statement.
    lines, blank_next = code.split("\n"), False
    for k, text_line in enumerate(lines):
        if blank_next or text_line.lstrip().startswith("#"):
            blank_next = text_line.rstrip().endswith("\\")
            lines[k] = ""
    code = "\n".join(lines)
    found = []
    stack = []  # per open brace: "scope", "function" or "block"
    line = 1
    last_end = 0  # where the statement before this brace ended
    for i, ch in enumerate(code):
        if ch == "\n":
            line += 1
        elif ch in ";}":
            kind = ""
            if ch == "}" and stack:
                kind, start, name = stack.pop()
                if kind == "function":
                    found.append((name, start, line - start + 1))
            if kind != "init":  # a member's brace initializer: the constructor's header goes on
                last_end = i + 1
        elif ch == "{":
            header = " ".join(code[last_end:i].split())
            in_body = any(kind not in ("scope", "init") for kind, _, _ in stack)
            if in_body:
                kind = "block"
            elif re.search(r"\)\s*:", header) and i > 0 and (code[i - 1].isalnum() or code[i - 1] == "_"):
                kind = "init"  # x_{a} in `Foo::Foo(int a) : x_{a} {`
            elif _SCOPE.search(header) and "(" not in header.split(":")[0]:
                kind = "scope"
            elif ")" in header and not _CONTROL.search(header) and not re.search(r"=\s*\[|=$", header):
                kind = "function"
            else:
                kind = "block"
            stack.append((kind, line, _function_name(header) if kind == "function" else ""))
            if kind != "init":
                last_end = i + 1
    return found


def long_files(root, paths):
    problems = []
    for path in paths:
        with open(os.path.join(root, path), encoding="utf-8") as f:
            count = sum(1 for _ in f)
        if count > MAX_FILE_LINES:
            problems.append(f"{path}: {count} lines, over {MAX_FILE_LINES}; split it")
    return problems


def long_functions(root, paths):
    report = []
    for path in paths:
        if not path.endswith((".cc", ".h")):
            continue
        with open(os.path.join(root, path), encoding="utf-8") as f:
            text = f.read()
        for name, start, count in functions(text):
            if count > MAX_FUNCTION_LINES:
                report.append((count, f"{path}:{start}: {name} is {count} lines"))
    return [text for _, text in sorted(report, reverse=True)]
