"""Shared by the benchmarks: machine facts and writing results as JSON."""
import json
import os
import platform
from pathlib import Path

RESULTS = Path(__file__).resolve().parents[1] / "results" / "benchmarks"


def machine():
    """Cores, memory and processor of this machine, to read every figure against."""
    memory_gib = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2 ** 30
    return {"cores": os.cpu_count(), "memory_gib": round(memory_gib, 1), "processor": platform.processor() or platform.machine(),
            "python": platform.python_version(), "load_average_1min": round(os.getloadavg()[0], 2)}


def write_result(name, figures):
    """Print ``figures`` and write them with the machine's facts to results/benchmarks/<name>.json."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    result = {"benchmark": name, "machine": machine(), **figures}
    text = json.dumps(result, indent=1)
    (RESULTS / f"{name}.json").write_text(text + "\n")
    print(text)
    return result
