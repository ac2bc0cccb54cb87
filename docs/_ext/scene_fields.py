"""``{scene-fields}``: the scene field table, rendered from
``taichi_slider.model.fields.FIELDS`` when the site is built (``markdown_table()``; the
table lives here only, so it never goes stale).

In a MyST page::

    ```{scene-fields}
    ```
"""

from __future__ import annotations

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.util.docutils import SphinxDirective


class SceneFields(SphinxDirective):
    """The table of every scene field: name, meaning, unit, allowed values, default."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        from taichi_slider.model import fields

        # The table is Markdown: parsed as the page's own text (MyST), so its inline
        # code and escaped bars read as Markdown.
        self.env.note_dependency(fields.__file__)
        container = nodes.container(classes=["scene-fields"])
        lines = StringList(fields.markdown_table().splitlines(), source="FIELDS")
        self.state.nested_parse(lines, self.content_offset, container)
        if not any(isinstance(n, nodes.table) for n in container.findall(nodes.table)):
            raise self.error("scene-fields: the table did not parse (a MyST page only)")
        return [container]


def setup(app):
    app.add_directive("scene-fields", SceneFields)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
