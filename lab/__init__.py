"""The lab: experiments, their reports, sweeps and the bench (fleet experiment, sweep, bench)."""
