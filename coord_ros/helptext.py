"""Help texts from docstrings: the first paragraph, in plain words.

Docstrings are written for Sphinx (``code``, :class:`~a.b.Name`); a ``--help`` shows them as a
terminal reads them: the whole first paragraph (not its first line, which may stop
mid-sentence), roles reduced to their names, no double backticks.
"""
import re

_ROLE = re.compile(r':(?:class|func|meth|mod|data|attr|exc|obj):`(~?)([^`]+)`')
_LITERAL = re.compile(r'``([^`]+)``')


def plain(text):
    """``text`` without Sphinx markup: a role's target (its last name with ``~``), double
    backticks off."""
    text = _ROLE.sub(lambda m: m.group(2).rsplit('.', 1)[-1] if m.group(1) else m.group(2),
                     text)
    return _LITERAL.sub(r'\1', text)


def summary(doc):
    """The first paragraph of ``doc`` on one line, in plain words."""
    first = (doc or '').strip().split('\n\n')[0]
    return plain(' '.join(line.strip() for line in first.splitlines()))
