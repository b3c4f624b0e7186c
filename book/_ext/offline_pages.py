"""Keep the built pages self-contained: drop the live-code (Thebe) scripts that Jupyter Book 1
adds to every page.

The book offers no live kernels, and those scripts name a CDN (unpkg) and are inserted twice by
Jupyter Book's configuration, which raises a JavaScript error on every page.  The pages load
everything else from their own ``_static``.
"""


def _drop_thebe(app, pagename, templatename, context, doctree):
    scripts = context.get("script_files")
    if not scripts:
        return
    kept = []
    for script in scripts:
        body = getattr(script, "attributes", {}).get("body", "") or ""
        if "thebe" in str(script).lower() or "THEBE_JS_URL" in body:
            continue
        kept.append(script)
    context["script_files"] = kept


def setup(app):
    app.connect("html-page-context", _drop_thebe)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
