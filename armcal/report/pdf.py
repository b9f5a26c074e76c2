"""report.pdf: the certificate, WeasyPrint's rendering of report.html's print CSS (A4, running
head, page N of M), so the PDF and the HTML are one content."""

from __future__ import annotations

import logging

from armcal.base.errors import OutputError


def pdf_bytes(page: str) -> bytes:
    """The PDF of one self-contained HTML page (plots as ``data:`` URIs: nothing is fetched).

    :raises OutputError: WeasyPrint or its system libraries (Pango) cannot be loaded.
    """
    try:
        import weasyprint
    except (ImportError, OSError) as err:  # OSError: Pango and friends missing
        raise OutputError(f"report.pdf: WeasyPrint cannot be loaded: {err}") from err
    logging.getLogger("weasyprint").setLevel(logging.ERROR)
    logging.getLogger("fontTools").setLevel(logging.ERROR)
    document = weasyprint.HTML(string=page, base_url=None)
    return bytes(document.write_pdf())
