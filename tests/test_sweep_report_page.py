"""The sweep report leads with its answer in words: read off a summary written by hand here."""

from __future__ import annotations

from forceobs.sensitivity.report.html import answer_lines, caption, index_html


def _summary():
    def th(axis, level):
        return {"trajectory": "wipe1", "parameter": "coulomb", "axis": axis, "limit_pct": 10.0,
                "unit": "%", "level": level, "level_neg": level, "level_pos": level}

    def sens(target, axis, S):
        return {"trajectory": "wipe1", "parameter": "coulomb", "target": target, "axis": axis,
                "metric": "mae", "S": S, "r2": 1.0, "S_neg": S, "S_pos": S, "unit": "N/%"}

    return {"settings": {"robot": "ulna7", "mape_limit": 10.0, "gain": 1000.0,
                         "levels": [-10.0, 0.0, 10.0], "parameters": ["coulomb"],
                         "friction": None},
            "ideal": {}, "residual_check": [], "notes": [], "timings": {},
            "thresholds": [th("x", 4.91), th("y", 7.44), th("z", None)],
            "sensitivity": [sens("joint2", "z", 0.081), sens("joint4", "x", -0.065),
                            sens("all", "x", 0.9)]}


def test_answer_names_the_limit_the_axis_and_the_joint_that_matters():
    (line,) = answer_lines(_summary())
    assert line.startswith("wipe1: know coulomb within 4.91 % on all joints to keep the force "
                           "error under 10 % on x (7.44 % for y)")
    assert "z stays under it over the whole swept range" in line
    # the all-joints fit is not a joint; the largest |S| among the joints is joint2's
    assert line.endswith("The joint that matters most: joint2 (0.081 N/% on z).")


def test_page_opens_with_the_answer_and_the_mape_figure_and_shows_units():
    page = index_html(_summary(), ["fig_4_10_estimate.png", "fig_4_23_coulomb_mape.png"], [])
    assert page.index("<h2>Answer</h2>") < page.index("fig_4_23_coulomb_mape.png") \
        < page.index("fig_4_10_estimate.png") < page.index("<h2>Settings</h2>")
    assert "<td>1000 1/s</td>" in page and "<td>-10.0, 0.0, 10.0</td>" in page
    assert "&quot;" not in page.split("<h2>Settings</h2>")[1]  # no JSON-quoted values
    assert caption("fig_4_21_mass_sensitivity.png").startswith("Sensitivity S per joint")
    assert "the mass error on all joints" in caption("fig_4_12_mass_residual.png")
    assert caption("fig_9_other.png") == "fig_9_other"
