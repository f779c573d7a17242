"""Run a sweep: ``rb-bullet sweep`` (``rb_bullet/sweeps.py``), kept under this name for the commands in the docs.

Usage: ``python tools/sweep.py --preset tower-F --seeds 10 --workers 2 --out runs/tower-F``.
"""
if __name__ == "__main__":  # Ctrl-C during the imports below: one line, no traceback
    from rb_bullet.startup import one_blas_thread, quiet_start_up
    quiet_start_up()
    one_blas_thread()   # the driver's own BLAS (its workers set one thread each)

    from rb_bullet.sweeps import main

    raise SystemExit(main())
