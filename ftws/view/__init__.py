"""The browser viewer: results in 3-D with viser (``ftws view``, :func:`ftws.view`).

``scene`` turns a result into what is drawn (numpy only), ``viewer`` serves
it with viser (the optional extra ``pip install 'ftws[view]'``, imported
only when a viewer starts), ``browser`` drives headless Chromium for
screenshots.
"""
