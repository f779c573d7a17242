"""``rb_bullet.experiments.join_cost`` as a script, kept under this name for the commands in the docs."""
if __name__ == "__main__":  # one BLAS thread, set before numpy loads
    from rb_bullet.startup import one_blas_thread
    one_blas_thread()

    from rb_bullet.experiments.join_cost import main

    raise SystemExit(main())
