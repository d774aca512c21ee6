"""``python -m bench.study``: the study runner (:mod:`bench.study.run`)."""

from bench.study.run import main

if __name__ == "__main__":
    main()
