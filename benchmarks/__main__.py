from benchmarks import cores
from benchmarks.run import main

cores.pin_to_one_core()  # per core means on one core: see benchmarks/cores.py and run.py's __main__
main()
