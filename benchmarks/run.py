"""Run named benchmarks: `python -m benchmarks.run studio meshik ...` (no names: all of them).

Each benchmark is a module of this folder with a ``main()`` that prints its figures and writes
results/benchmarks/<name>.json. Two take hours and are best named on their own, in the background:
``long_corpus`` (the workflow on a 10-minute corpus) and ``speakers`` (the demo on studio seeds 1-5 at 45 s and
90 s, every figure per speaker with the mean and the worst cell). Options after ``--`` go to each named benchmark:
``python -m benchmarks.run utterance -- --run ../other-checkout`` (a finished run elsewhere).
"""
import importlib
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def available():
    return sorted(path.stem for path in HERE.glob("*.py") if path.stem not in ("__init__", "run", "common"))


def main(names, options=()):
    for name in names or available():
        module = importlib.import_module(f"benchmarks.{name}")
        if not hasattr(module, "main"):
            raise SystemExit(f"benchmarks/{name}.py has no main(); run it as a script instead")
        sys.argv = [str(HERE / f"{name}.py"), *options]  # the names are not options of the benchmark's own parser
        module.main()


if __name__ == "__main__":
    arguments = sys.argv[1:]
    split = arguments.index("--") if "--" in arguments else len(arguments)
    main(arguments[:split], arguments[split + 1:])
