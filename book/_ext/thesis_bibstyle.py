"""A pybtex style whose citation labels are the BibTeX keys, so that the book cites the
references exactly as the thesis does: [Bro83], [SSVO09], [Fon02a], ..."""

from pybtex.plugin import register_plugin
from pybtex.style.formatting.unsrt import Style as UnsrtStyle
from pybtex.style.labels import BaseLabelStyle


class KeyLabelStyle(BaseLabelStyle):
    """Label every entry with its key."""

    def format_labels(self, sorted_entries):
        for entry in sorted_entries:
            yield entry.key


class ThesisStyle(UnsrtStyle):
    """Unsorted-style references, labelled by key and sorted by key."""

    default_label_style = "thesis_keys"
    default_sorting_style = "none"

    def sort(self, entries):
        return sorted(entries, key=lambda entry: entry.key.lower())


def setup(app):
    register_plugin("pybtex.style.labels", "thesis_keys", KeyLabelStyle)
    register_plugin("pybtex.style.formatting", "thesis", ThesisStyle)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
