"""One router per resource: health, motions, operations (and jobs, owned by "jobs")."""
