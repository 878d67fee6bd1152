"""The paper's numbers and claims, and a run's verdicts against them: the reference values
(:mod:`~flowpost.validation.reference`, ``paper_reference.toml``), ``flowpost validate``
(:mod:`~flowpost.validation.validate`), the claims of Sect. 5 and 6 with their rules
(:mod:`~flowpost.validation.claims`, :mod:`~flowpost.validation.claims_sensitivity`,
``paper_claims.toml``)."""
