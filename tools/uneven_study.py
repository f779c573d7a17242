"""``rb_bullet.experiments.uneven_study`` as a script: how each robot's structure conforms to uneven ground."""
if __name__ == "__main__":  # one BLAS thread, set before numpy loads
    from rb_bullet.startup import one_blas_thread
    one_blas_thread()

    from rb_bullet.experiments.uneven_study import main

    raise SystemExit(main())
