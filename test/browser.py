"""A page opened in a real browser: Debian's headless Chromium (./tasks test installs it),
on a file URL, with everything that would reach out to a network switched off."""
import os
import re
import shutil
import subprocess

import matplotlib.image
import numpy as np
import pytest

FLAGS = ('--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
         '--disable-background-networking', '--disable-component-update', '--disable-sync',
         '--hide-scrollbars')
TIMEOUT_S = 120.0  # a loaded machine starts Chromium slowly


def chromium():
    path = shutil.which('chromium')
    if path is None:
        message = 'chromium is not installed: ./tasks test installs it (as root)'
        if os.environ.get('CI'):
            pytest.fail(message)
        pytest.skip(message)
    return path


def _run(page, profile, *flags):
    return subprocess.run(
        [chromium(), *FLAGS, f'--user-data-dir={profile}', '--virtual-time-budget=10000',
         *flags, page.resolve().as_uri()],
        capture_output=True, text=True, timeout=TIMEOUT_S, check=True, stdin=subprocess.DEVNULL)


def body_after_load(page, profile):
    """The data attributes of the page's <body> once it has loaded and its scripts ran."""
    dom = _run(page, profile, '--dump-dom').stdout
    body = re.search(r'<body([^>]*)>', dom)
    assert body, f'no <body> in what Chromium rendered of {page}'
    return dict(re.findall(r'data-([\w-]+)="([^"]*)"', body.group(1)))


def screenshot(page, profile, path, height=6000):
    """A PNG of the page at 1280 px wide; returns it as an array (rows, columns, channels)."""
    _run(page, profile, f'--screenshot={path}', f'--window-size=1280,{height}')
    return matplotlib.image.imread(path)


def ink(image):
    """Share of pixels that are not (near) white: 0 for a blank page."""
    return float(np.mean(image[..., :3].min(axis=-1) < 0.9))


def opened_in_chromium(page, tmp_path):
    """The page's self-check after load in a real browser, and how much of its
    screenshot is drawn."""
    body = body_after_load(page, tmp_path / 'profile-dom')
    image = screenshot(page, tmp_path / 'profile-shot', tmp_path / 'review.png')
    return body, ink(image)


def assert_loads_and_draws(page, tmp_path, figures):
    body, drawn = opened_in_chromium(page, tmp_path)
    assert body.get('ready') == 'yes', body
    assert body.get('errors') == '', body['errors']
    assert int(body['figures']) >= figures and body['drawn'] == body['figures'], body
    assert drawn > 0.01, f"the screenshot is {100 * drawn:.1f} % drawn: blank"
