"""``make_report``: a fit folder in, ``index.html`` plus figures out."""
from __future__ import annotations

import datetime as dt
import time
import warnings as _warnings
from pathlib import Path

from .. import __version__
from .._errors import VidaInputError
from .._outputs import check_output_folder, output_lock, reading_folder, staged_output_dir
from . import sections as SEC
from ._context import load_context

#: Folder (inside the output) the figures go to.
FIG_DIR = "figures"


def make_report(fit_dir, out, command=None) -> Path:
    """Write the report of the fit folder ``fit_dir`` into the folder ``out``.

    The whole folder is staged and moved into place only when complete, so a
    bad input writes nothing.

    Returns
    -------
    Path
        ``out/index.html``.

    Raises
    ------
    VidaInputError
        Not a fit folder, another tool's or a newer format, a damaged file in
        it, the tracks file the fit read is gone, or ``out`` cannot be written
        (it is, or holds, the fit folder).
    """
    out = Path(out)
    fit_dir = Path(fit_dir)
    check_output_folder(out, inputs=[fit_dir])
    t0 = time.perf_counter()
    with output_lock(out), staged_output_dir(out) as stage:
        with reading_folder(fit_dir):  # one version of the fit folder, even if a refit swaps a new one in
            ctx = load_context(fit_dir, stage / FIG_DIR)
            (stage / "summary.json").write_bytes((fit_dir / "summary.json").read_bytes())
        check_output_folder(out, inputs=[ctx.summary["input"].get("path")])
        try:
            with _warnings.catch_warnings():
                # ArviZ 0.23 calls a matplotlib helper deprecated in 3.11: its notice, not ours
                _warnings.filterwarnings("ignore", message=".*alias_mapping to normalize_kwargs.*")
                sections = [s for s in (b(ctx) for b in SEC.BUILDERS) if s is not None]
        except KeyError as exc:  # a section's entry missing from an edited or damaged summary.json
            raise VidaInputError(f"'{fit_dir / 'summary.json'}' lacks the entry {exc}; rerun 'vida fit'") from None
        warnings = list(ctx.summary.get("warnings") or []) + SEC.diagnostic_problems(ctx) + ctx.warnings
        html = _render(ctx, sections, warnings, __version__, command, time.perf_counter() - t0)
        (stage / "index.html").write_text(html, encoding="utf-8")
    return out / "index.html"


def _render(ctx, sections, warnings, version, command, elapsed) -> str:
    import jinja2  # imported when a page is rendered, not by the `vida` parser

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("vida_bayes.report", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"]),
        trim_blocks=True,
        lstrip_blocks=True,
    )
    template = env.get_template("index.html.j2")
    s = ctx.summary
    return template.render(
        summary=s,
        method=ctx.method,
        sections=sections,
        warnings=warnings,
        version=version,
        command=" ".join(command) if command else None,
        date=dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
        elapsed=f"{elapsed:.1f}",
        fit_path=str(ctx.fit.path),
    )
