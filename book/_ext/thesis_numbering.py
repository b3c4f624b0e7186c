"""Number each chapter of the book as the thesis does: notebooks/chNN_*.ipynb is chapter NN.

Sphinx numbers the chapters of a numbered toctree consecutively, so a chapter that is not
reproduced yet would shift every later chapter and figure number.  This extension rewrites the
first component of the section numbers of chapter notebooks after Sphinx has assigned them
(figure numbers are derived from section numbers afterwards, so Figure 8.12 stays 8.12).
"""

import re

from docutils import nodes

CHAPTER = re.compile(r"notebooks/ch(\d+)_")


def _with_chapter(secnum, chapter):
    """The same section number with its first component replaced, keeping the container type
    (tuples are used as dictionary keys when figures are numbered; lists elsewhere)."""
    return type(secnum)([chapter, *secnum[1:]])


def _renumber(env):
    for docname, numbers in env.toc_secnumbers.items():
        match = CHAPTER.match(docname)
        if not match:
            continue
        chapter = int(match.group(1))
        for anchor, secnum in list(numbers.items()):
            if secnum:
                numbers[anchor] = _with_chapter(secnum, chapter)
        if docname in env.tocs:
            for reference in env.tocs[docname].findall(nodes.reference):
                secnum = reference.get("secnumber")
                if secnum:
                    reference["secnumber"] = _with_chapter(secnum, chapter)
        title = env.titles.get(docname)
        if title is not None and title.get("secnumber"):
            title["secnumber"] = _with_chapter(title["secnumber"], chapter)


def _patch(app):
    try:  # Jupyter Book's collector renumbers after Sphinx's: patch the last one in the chain
        from sphinx_external_toc.collectors import TocTreeCollectorWithStyles as TocTreeCollector
    except ImportError:  # pragma: no cover
        from sphinx.environment.collectors.toctree import TocTreeCollector

    assign = TocTreeCollector.assign_section_numbers
    if getattr(assign, "_thesis_numbering", False):
        return

    def assign_section_numbers(self, env):
        rewrite = assign(self, env)
        _renumber(env)
        return rewrite

    assign_section_numbers._thesis_numbering = True
    TocTreeCollector.assign_section_numbers = assign_section_numbers


def setup(app):
    # patch after every extension (sphinx-multitoc-numbering among them) has been set up
    app.connect("builder-inited", _patch)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
