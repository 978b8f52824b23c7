"""Shared helpers for benchmarks: timing by repeats and a plain-text table."""
from __future__ import annotations

import statistics
import subprocess
import time
from collections.abc import Callable, Sequence
from pathlib import Path


def time_call(fn: Callable[[], object], *, repeats: int = 30, warmup: int = 3) -> list[float]:
    """Wall-clock seconds of ``repeats`` calls of ``fn`` after ``warmup`` untimed ones."""
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - start)
    return samples


def median(samples: Sequence[float]) -> float:
    return statistics.median(samples)


def percentile(samples: Sequence[float], q: float) -> float:
    ordered = sorted(samples)
    return ordered[min(len(ordered) - 1, int(round(q / 100.0 * (len(ordered) - 1))))]


def print_table(title: str, header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """Print a GitHub-markdown table (so it can be pasted into the README); returns it."""
    cells = [[str(c) for c in header]] + [[_fmt(c) for c in row] for row in rows]
    widths = [max(len(row[i]) for row in cells) for i in range(len(header))]
    lines = [title]
    for k, row in enumerate(cells):
        lines.append("| " + " | ".join(c.ljust(w) for c, w in zip(row, widths)) + " |")
        if k == 0:
            lines.append("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    print("\n" + "\n".join(lines))
    return "\n".join(lines)


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.3g}" if abs(value) < 100 else f"{value:.0f}"
    return str(value)


def run_logged(cmd: Sequence[str], log_path: Path, tag: str,
               echo: Callable[[str], bool] = lambda line: False) -> float:
    """Run one command of the stack, its output to ``log_path`` (and the lines ``echo`` picks to
    stdout, as progress); its wall time (s). A failure raises with the log's tail."""
    print(f"[{tag}] $ {' '.join(cmd)}", flush=True)
    start = time.monotonic()
    with open(log_path, "w", encoding="utf-8") as log:
        child = subprocess.Popen(list(cmd), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                 text=True, bufsize=1)
        for line in child.stdout:
            log.write(line)
            if echo(line):
                print(f"[{tag}]   {line.rstrip()}", flush=True)
        code = child.wait()
    wall = time.monotonic() - start
    if code != 0:
        tail = log_path.read_text(encoding="utf-8", errors="replace")[-3000:]
        raise RuntimeError(f"{cmd[0]} failed ({code}) after {wall:.0f} s; {log_path}:\n{tail}")
    return wall


def merged_dataset(collections: Sequence[Path], out: Path, tag: str) -> Path:
    """The training dataset of star-collect outputs: a single one's own, or their episodes merged
    by star-export into ``out/dataset``."""
    if len(collections) == 1:
        return Path(collections[0]) / "dataset"
    dataset = out / "dataset"
    run_logged(["star-export", *(str(Path(c) / "episodes") for c in collections), "-o",
                str(dataset), "--overwrite", "--no-progress"], out / "export.log", tag)
    return dataset


def policy_chunk_errors(checkpoint: Path, dataset: Path,
                        frames: Callable[[object], Sequence[int]],
                        steps: Sequence[int | None]) -> dict:
    """Offline chunk errors (``star_policy.evaluation.offline``) of a checkpoint on the samples
    ``frames(chunk_dataset)`` of a dataset directory, seeded noise per sample; one thread."""
    import torch

    from star_policy.evaluation.offline import offline_chunk_errors
    from star_policy.model.policy import VTLAPolicy
    from star_policy.training.data import ChunkDataset

    torch.set_num_threads(1)
    policy = VTLAPolicy.from_checkpoint(checkpoint)
    data = ChunkDataset(dataset, policy.model.cfg, policy.builder.prompt.tokenizer,
                        policy.norm_stats)

    def infer(index: int):
        o = data.raw_observation(index)
        return policy.infer(o.images, o.tactile_images, o.state, o.instruction, seed=index)

    chosen = frames(data)
    start = time.monotonic()
    errors = offline_chunk_errors(infer, data, chosen, steps=steps)
    errors["chunks"] = len(chosen)
    errors["wall_s"] = time.monotonic() - start
    return errors
