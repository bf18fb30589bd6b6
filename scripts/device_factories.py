"""Rule 9 of check_layout.py: the model's tensors are made on their input's device.

A LibTorch factory (torch::zeros, at::arange, ...) given no options makes a CPU tensor, whatever
device the module and its inputs are on; in a GPU run that is a device mismatch, or a silent
round trip through the host. So in the .cc and .h files under model/ and plugins/ every factory
call's argument list (parentheses balanced, across lines) must name its options or device:
x.options(), torch::TensorOptions().device(...), x.device(), an `options`, `opts` or `device`
variable, options.dtype(...) (but not options.rows: a config struct called options is no
tensor options). A tensor meant for the host (filled through an accessor, a parameter's init
drawn before module->to()) carries `// host: <why>` on the call's line or on a line of its
statement before it (the line before the call counts in any case).
Comments and string literals are blanked before matching, so neither a factory named in a
comment nor a parenthesis inside a message counts.
"""
import os
import re

SCANNED = ("model/", "plugins/")
FACTORY = re.compile(r"\b(?:torch|at)::(?:zeros|ones|empty|full|arange|linspace|logspace|eye|tensor|from_blob|randn|"
                     r"randint|rand|scalar_tensor|empty_strided)\s*\(")
# An identifier that can be tensor options or a device: x.options(), TensorOptions, opts, device,
# x.device(). Followed by "." or "->" it is such a thing only when a TensorOptions method follows
# (options.dtype(...)); `options.rows` is a config struct, not options.
OPTIONS_WORD = re.compile(r"\b\w*(?:options|opts|device)\w*\b\s*(\.|->)?\s*(\w*)", re.I)
OPTIONS_METHODS = {"dtype", "device", "layout", "requires_grad", "pinned_memory", "memory_format"}
HOST_MARK = re.compile(r"//\s*host:\s*\S")
STATEMENT_END = ";{}"


def blank_comments_and_strings(text):
    """text with comments and the insides of string and character literals as spaces (line
    breaks kept, so offsets and line numbers stay those of the file)."""
    out = list(text)
    i, n = 0, len(text)

    def blank(begin, end):
        for k in range(begin, end):
            if out[k] != "\n":
                out[k] = " "

    while i < n:
        c = text[i]
        if text.startswith("//", i):
            end = text.find("\n", i)
            end = n if end < 0 else end
            blank(i, end)
            i = end
        elif text.startswith("/*", i):
            end = text.find("*/", i + 2)
            end = n if end < 0 else end + 2
            blank(i, end)
            i = end
        elif c == 'R' and text.startswith('R"', i) and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            open_paren = text.find("(", i + 2)
            delimiter = text[i + 2:open_paren]
            end = text.find(")" + delimiter + '"', open_paren)
            end = n if end < 0 else end + len(delimiter) + 2
            blank(i + 2, end - 1)
            i = end
        elif c == '"' or (c == "'" and (i == 0 or not text[i - 1].isalnum())):  # 1'000 is a digit separator
            k = i + 1
            while k < n and text[k] != c and text[k] != "\n":
                k += 2 if text[k] == "\\" else 1
            blank(i + 1, min(k, n))
            i = k + 1
        else:
            i += 1
    return "".join(out)


def call_arguments(code, open_paren):
    """The text between the factory's parenthesis and its balanced closing one."""
    depth = 0
    for k in range(open_paren, len(code)):
        if code[k] == "(":
            depth += 1
        elif code[k] == ")":
            depth -= 1
            if depth == 0:
                return code[open_paren + 1:k]
    return code[open_paren + 1:]


def names_options(arguments):
    return any(not m.group(1) or m.group(2) in OPTIONS_METHODS for m in OPTIONS_WORD.finditer(arguments))


def marked_host(lines, code, start, line):
    """Whether `// host: why` stands on the call's line, the line before it, or any line of its
    statement before it."""
    statement = max(code.rfind(ch, 0, start) for ch in STATEMENT_END)
    first = min(code.count("\n", 0, statement) + 1 if statement >= 0 else 1, line - 1)
    return any(HOST_MARK.search(lines[k - 1]) for k in range(max(first, 1), line + 1))


def host_factories(root, path):
    with open(os.path.join(root, path), encoding="utf-8") as f:
        text = f.read()
    code = blank_comments_and_strings(text)
    lines = text.split("\n")
    problems = []
    for m in FACTORY.finditer(code):
        if names_options(call_arguments(code, m.end() - 1)):
            continue
        line = code.count("\n", 0, m.start()) + 1
        if marked_host(lines, code, m.start(), line):
            continue
        name = re.sub(r"\s+", "", m.group(0)[:-1])
        problems.append(f"{path}:{line}: {name}(...) makes a tensor on the CPU whatever its input's device; "
                        f"pass the input's options, or mark it `// host: why`")
    return problems


def host_factory_calls(root, files):
    """The problems: factory calls in model/ and plugins/ with neither options nor a host mark."""
    problems = []
    for path in files:
        if path.startswith(SCANNED) and path.endswith((".cc", ".h")):
            problems += host_factories(root, path)
    return problems
