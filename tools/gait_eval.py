"""Tally the gait over random starts (``rb_bullet.experiments.gait_eval``), kept under this name for the docs.

Usage: ``python tools/gait_eval.py --table --seeds 20 --monitor --out docs/gait_eval.json``.
"""
if __name__ == "__main__":  # Ctrl-C during the imports below: one line, no traceback
    from rb_bullet.startup import one_blas_thread, quiet_start_up
    quiet_start_up()
    one_blas_thread()

    from rb_bullet.experiments.gait_eval import main

    raise SystemExit(main())
