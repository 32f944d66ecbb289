"""Package data: the Jinja templates (found as `granopack.templates` once installed)."""
