"""``animtool passes``: the passes a pipeline can use, with their options (``--reference``
prints a complete commented pipeline)."""

from __future__ import annotations

import textwrap
from typing import Any

import click

from animtool import pipeline as pl
from animtool.cli.options import echo_json, format_option


def _option_dict(o: pl.OptionSpec) -> dict[str, Any]:
    return {"key": o.key, "cli": o.cli_name, "type": o.type_text, "default": o.default,
            "default_text": o.default_description, "unit": o.unit, "range": o.range_text,
            "choices": list(o.choices), "help": o.help}


@click.command("passes")
@click.option("--reference", is_flag=True,
              help="Print a complete commented pipeline (TOML) with every option at its "
                   "default.")
@format_option
def passes(reference: bool, output_format: str) -> None:
    """List the passes a pipeline can use, with their options, defaults, units and ranges."""
    from animtool.cli.main import current_registry

    reg = current_registry()
    if reference:
        click.echo(pl.reference_toml(reg), nl=False)
        return
    if output_format == "json":
        echo_json({"passes": [{"name": s.name, "summary": s.summary, "aliases": list(s.aliases),
                               "options": [_option_dict(o) for o in s.options]} for s in reg],
                   "absent": [e.name for e in reg.absent]})
        return
    wrap = textwrap.TextWrapper(width=96, initial_indent="      ", subsequent_indent="      ")
    for spec in reg:
        click.echo(f"{spec.name}: {spec.summary}")
        for o in spec.options:
            facts = [o.type_text]
            if o.unit and o.unit != "length":
                facts.append(o.unit)
            if o.range_text:
                facts.append(f"range {o.range_text}")
            click.echo(f"  {o.key} = {o.default_description}  [{'; '.join(facts)}]")
            if o.help:
                click.echo(wrap.fill(o.help))
        click.echo("")
    if reg.absent:
        click.echo("not in this version: " + ", ".join(e.name for e in reg.absent))
    click.echo(f"Lengths: {pl.LENGTH_HELP}. 'animtool passes --reference' prints a pipeline "
               "with every option.")
