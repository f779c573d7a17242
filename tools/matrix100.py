"""The 100-seed matrix (``rb_bullet/experiments/matrix100.py``): ``status``, ``run`` and ``pack``."""
if __name__ == "__main__":
    from rb_bullet.experiments.matrix100 import main

    raise SystemExit(main())
