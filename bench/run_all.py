"""Run every benchmark of bench/ and print its figures."""
import pathlib
import runpy

HERE = pathlib.Path(__file__).parent
for script in sorted(HERE.glob("bench_*.py")):
    print(f"== {script.name}")
    runpy.run_path(str(script), run_name="__main__")
