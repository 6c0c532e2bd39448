"""Reference text made from the parameter Specs: `its parameters` and the README's table."""

from __future__ import annotations

from its_sim_node.scene.parameters import template

MARKDOWN_HEADER = "| parameter | unit | allowed | what |\n|---|---|---|---|"


def parameter_table(*, markdown: bool = False) -> str:
    """Every parameter name with its unit, allowed values and meaning, as aligned text or as a
    Markdown table (the README's, which a test keeps equal to this)."""
    rows = []
    for name, spec in template():
        allowed = " ".join(filter(None, [spec.allowed(), "(read-only)" if spec.read_only else ""]))
        rows.append((name, spec.unit, allowed, spec.help))
    if markdown:
        lines = [MARKDOWN_HEADER]
        lines += [
            f"| `{n}` | {u} | {a.replace('|', '/')} | {h.replace('|', '/')} |"
            for n, u, a, h in rows
        ]
        return "\n".join(lines)
    lines = []
    for name, unit, allowed, help in rows:
        head = name + (f" [{unit}]" if unit else "")
        lines.append(f"{head}: {allowed}" if allowed else head)
        lines.append(f"    {help}")
    return "\n".join(lines)
