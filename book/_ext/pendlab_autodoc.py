"""Sphinx extension of the book: autodoc of pendlab's constants and properties under napoleon.

napoleon reads the first line of a constant's or a property's docstring as ``type: description``
when it holds a colon, so ``y = C x: the cart position ...`` would become a type named "y = C x".
pendlab documents these in prose, never with an inline type; after napoleon has run, the
"type" it split off is put back in front of the sentence it came from.
"""

from __future__ import annotations


def _restore_prose(app, what, name, obj, options, lines):
    ours = name.startswith(("pendlab.", "pendlab_grader."))
    if what not in ("data", "attribute", "property") or not ours:
        return
    typed = [i for i, line in enumerate(lines) if line.startswith(":type: ")]
    if not typed:
        return
    head = lines[typed[0]].removeprefix(":type: ")
    del lines[typed[0]]
    while lines and not lines[-1].strip():
        lines.pop()
    first = next((i for i, line in enumerate(lines) if line.strip()), None)
    if first is None:
        lines.append(head)
    else:
        lines[first] = f"{head}: {lines[first].lstrip()}"


def setup(app):
    # napoleon listens at the default priority, 500; a higher number runs after it.
    app.connect("autodoc-process-docstring", _restore_prose, priority=600)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
