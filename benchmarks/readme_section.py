"""Each benchmark owns one block of benchmarks/README.md between its own markers."""

from pathlib import Path


def write_marked_section(path: Path, start: str, end: str, body: str, heading_if_new: str = "") -> None:
    """Replace the text between ``start`` and ``end`` with ``body``, or append the marked block
    (after ``heading_if_new``) when the markers are missing; nothing else is touched."""
    text = path.read_text() if path.exists() else ""
    block = f"{start}\n{body}\n{end}"
    if start in text and end in text:
        head, rest = text.split(start, 1)
        text = head + block + rest.split(end, 1)[1]
    else:
        text = text.rstrip() + ("\n\n" if text else "") + heading_if_new + block + "\n"
    path.write_text(text)
