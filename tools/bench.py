"""The benchmarks (``rb_bullet.experiments.bench``) as a script, kept under this name for the commands in the docs."""
if __name__ == "__main__":  # one BLAS thread, set before numpy loads: the figures are for one core
    from rb_bullet.startup import one_blas_thread
    one_blas_thread()

    from rb_bullet.experiments.bench.cli import main

    raise SystemExit(main())
