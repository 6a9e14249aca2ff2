"""The sections of benchmarks/results.md: each benchmark writes its own."""

from __future__ import annotations


def write_section(path, name: str, text: str) -> None:
    """Put `text` into the results file between <!-- name --> and <!-- /name -->, replacing that
    section when it is there and leaving every other benchmark's section as it is."""
    begin, end = f"<!-- {name} -->", f"<!-- /{name} -->"
    body = text if text.startswith(begin) else f"{begin}\n{text.rstrip()}\n{end}"
    old = path.read_text(encoding="utf-8") if path.exists() else ""
    if begin in old and end in old:
        head, rest = old.split(begin, 1)
        new = head + body.rstrip("\n") + rest.split(end, 1)[1]
    else:
        new = body.rstrip("\n") + "\n\n" + old.lstrip("\n") if name == "bench_solve" else (
            old.rstrip("\n") + ("\n\n" if old else "") + body)
    path.write_text(new.rstrip("\n") + "\n", encoding="utf-8")
