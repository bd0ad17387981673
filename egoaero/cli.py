"""The `egoaero` command (a thin typer layer; the work is in egoaero.pipeline / egoaero.synth)."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import List, Optional

import typer

from egoaero.cli_support import fail_on_user_error, progress_printer

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="EgoAERO: one egocentric RGB-D demonstration to a dexterous robot policy, without CAD.")


@app.command()
def synth(out: Path = typer.Argument(..., help="sequence directory to create"),
          seed: int = typer.Option(0, help="random seed (same seed, same sequence)"),
          frames: Optional[int] = typer.Option(None, help="number of frames (default: conf/synth)"),
          object: Optional[str] = typer.Option(None, "--object", help="built-in object (see `egoaero objects`)"),
          mesh: Optional[Path] = typer.Option(None, help="any mesh file (OBJ/PLY/GLB/glTF, metres)"),
          motion: str = typer.Option("pick_place", help="pick_place | pour | push"),
          hard: bool = typer.Option(False, "--hard", help="full occlusion stretch, imperfect masks, big turns"),
          overwrite: bool = typer.Option(False, help="replace OUT if it exists"),
          override: List[str] = typer.Option([], "-o", help="config override key=value (e.g. synth.rgb_noise=0)")) -> None:
    """Generate a synthetic egocentric RGB-D demo with ground truth (rendered with SAPIEN)."""
    from egoaero.config import compose
    from egoaero.pipeline.synth import synth_config
    from egoaero.synth.generate import SynthPipeline

    with fail_on_user_error("synth"):
        if mesh is not None and not mesh.is_file():
            raise FileNotFoundError(f"{mesh}: mesh file not found")
        cfg = synth_config(compose(override), frames)
        pipeline = SynthPipeline(cfg, seed=seed, motion=motion, hard=hard,
                                 object_name=None if mesh else (object or "mug"), mesh_path=mesh)
        report = pipeline.run(out, progress=progress_printer("synth"), overwrite=overwrite)
    typer.echo(json.dumps(asdict(report), indent=1))


@app.command()
def objects() -> None:
    """List the built-in synthetic objects and motions."""
    from egoaero.synth.motions import MOTIONS
    from egoaero.synth.objects import _BUILDERS

    typer.echo("objects:")
    for name, (_, _, grasp, low) in _BUILDERS.items():
        typer.echo(f"  {name:12s} {grasp.kind} grasp{', low texture' if low else ''}")
    typer.echo("motions: " + ", ".join(MOTIONS))


@app.command()
def validate(seq: Path = typer.Argument(..., help="sequence directory (egoaero-seq/1)"),
             quick: bool = typer.Option(False, help="skip decoding every frame")) -> None:
    """Check a sequence against the contract; exit 2 with one line naming the file and the problem."""
    from egoaero.io import validate_sequence

    with fail_on_user_error("validate"):
        s = validate_sequence(seq, check_frames=not quick)
    typer.echo(f"{seq}: ok ({s.num_frames} frames, {s.image_size[0]}x{s.image_size[1]})")


@app.command()
def run(seq: Path = typer.Argument(..., help="sequence directory"),
        out: Path = typer.Option(..., "--out", help="run directory"),
        until: Optional[str] = typer.Option(None, help="last stage to run"),
        override: List[str] = typer.Option([], "-o", help="config override key=value")) -> None:
    """Run the pipeline's stages on one sequence (the same code DVC runs)."""
    from egoaero.config import compose
    from egoaero.pipeline import run_sequence

    with fail_on_user_error("run"):
        run_sequence(seq, out, compose(override), until=until, log=typer.echo)


@app.command(name="eval")
def eval_(seq: Path = typer.Argument(..., help="sequence directory (with gt/)"),
          run_dir: Path = typer.Argument(..., metavar="RUN", help="run directory"),
          json_path: Optional[Path] = typer.Option(None, "--json", help="write the metrics JSON here"),
          override: List[str] = typer.Option([], "-o", help="config override key=value")) -> None:
    """Compare a run with the sequence's ground truth (metrics contract)."""
    from egoaero.config import compose
    from egoaero.io import atomic_write_json
    from egoaero.pipeline.score import score

    with fail_on_user_error("eval"):
        if not run_dir.is_dir():
            raise FileNotFoundError(f"{run_dir}: run directory not found")
        metrics = score(seq, run_dir, compose(override))
        if json_path:
            atomic_write_json(json_path, metrics)
    typer.echo(json.dumps(metrics, indent=1, sort_keys=True))


def main() -> None:
    app()


if __name__ == "__main__":
    main()
