"""pipeline.reference: every registered pass with every option, as one commented pipeline."""

from __future__ import annotations

import textwrap

from animtool.options import LENGTH_HELP, OptionSpec, toml_value
from animtool.pipeline.registry import Registry, registry

__all__ = ["option_facts", "reference_toml"]


def option_facts(o: OptionSpec) -> str:
    """``type; unit: U; range: R; default: D`` of one option (the reference's second line)."""
    facts = [o.type_text]
    if o.unit and o.unit != "length":
        facts.append(f"unit: {o.unit}")
    if o.range_text:
        facts.append(f"range: {o.range_text}")
    facts.append(f"default: {o.default_description}")
    return "; ".join(facts)


def reference_toml(registry_: Registry | None = None, width: int = 96) -> str:
    """A complete, commented pipeline: every registered pass with every option at its default.

    Options that are unset by default are written commented out, with an example value. The
    text parses as a valid pipeline (each pass once, in registry order).
    """
    reg = registry_ or registry()
    wrap = textwrap.TextWrapper(width=width, initial_indent="# ", subsequent_indent="# ")
    lines = [
        "# animtool pipeline reference: every pass and every option, at its default.",
        "# A pipeline is an ordered list of [[pass]] tables; an option left out takes its",
        "# default. Keys are the pass's CLI options with dashes as underscores",
        "# (--max-error -> max_error).",
        f"# Lengths: {LENGTH_HELP}.",
        "# Run: animtool run PIPELINE.toml IN -o OUT; animtool batch PIPELINE.toml INPUTS... "
        "--out-dir DIR",
    ]
    if reg.absent:
        lines.append("# Not in this version: " + ", ".join(e.name for e in reg.absent) + ".")
    for spec in reg:
        lines += ["", wrap.fill(f"{spec.name}: {spec.summary}"), "[[pass]]",
                  f"name = {toml_value(spec.name)}"]
        for o in spec.options:
            lines.append("")
            if o.help:
                lines.append(wrap.fill(o.help))
            lines.append(wrap.fill(option_facts(o)))
            if o.default is not None:
                lines.append(f"{o.key} = {toml_value(o.default)}")
            elif o.example is not None:
                lines.append(f"# {o.key} = {toml_value(o.example)}")
            else:
                lines.append(f"# {o.key} =")
    return "\n".join(lines) + "\n"
