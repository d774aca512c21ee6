"""Study reproducers: the stages of ``stages.yaml`` (``python -m bench.study``) and the scripts that write the
study pages' other generated sections (``python -m bench.study.refine_suite`` ...)."""
