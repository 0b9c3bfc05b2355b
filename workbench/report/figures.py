"""Shared figure output: atomic PNG writes (temporary name in the target folder, then rename)."""

from __future__ import annotations

import os
from pathlib import Path


def save_figure(fig, out: str | Path, dpi: int = 110) -> Path:
    import matplotlib.pyplot as plt
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}.png")
    try:
        fig.savefig(tmp, dpi=dpi)
        os.replace(tmp, out)
    finally:
        plt.close(fig)
        try:
            tmp.unlink(missing_ok=True)          # left only when the write or the rename failed
        except OSError:
            pass
    return out
