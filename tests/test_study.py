"""Chapter 6's ablations: well-formed variants, the extra demonstrations, the plot."""

import matplotlib.pyplot as plt
import numpy as np
import pytest

from oneshot.lab import study
from oneshot.pictures import figures


@pytest.mark.parametrize("env_id", list(study.VARIANTS))
def test_every_ablation_variant_has_its_own_file_and_reuses_chapter_4s_rows(env_id):
    variants = study.ablation_variants(env_id)
    slugs = [study._slug(v.name) for v in variants]
    assert len(set(slugs)) == len(slugs)
    by_name = {v.name: v for v in study.VARIANTS[env_id]}
    for variant in variants:  # a shared name must mean the same settings, or resuming mixes
        if variant.name in by_name:
            assert variant.spec(env_id, 5) == by_name[variant.name].spec(env_id, 5)
    for ablation in study.ABLATIONS[env_id]:
        for points in ablation.series.values():
            batches = {v.spec(env_id, 5)["settings"]["window"]
                       * v.spec(env_id, 5)["settings"]["windows_per_update"] for _, v in points}
            assert batches == {400}, ablation.title  # one setting varies, not the batch too


def test_a_multi_demonstration_variant_adds_distinct_expert_episodes():
    demos = study.study_demonstrations("Pendulum-v1", study.Variant("three", demos=3))
    assert len(demos) == 3
    assert demos[0].seed == study.study_demonstration("Pendulum-v1", None).seed
    assert [d.seed for d in demos[1:]] == [study.EXTRA_DEMO_SEED, study.EXTRA_DEMO_SEED + 1]
    assert not np.allclose(demos[1].observations[0], demos[2].observations[0])


def test_a_units_key_names_its_demonstrations_recipe_not_their_bytes(monkeypatch):
    # a recorded episode rounds differently on another CPU; the key must not, or a study
    # could not resume there, but another shipped expert must still change it
    variant = study.Variant("three", demos=3)
    unit = study.variant_unit("Pendulum-v1", variant)
    assert "demo_digests" not in unit.settings
    assert unit.settings["demo_seed"] is None and unit.settings["demos"] == 3
    shipped = study.study_demonstration("Pendulum-v1", None)
    assert unit.settings["sources"]["shipped_demo"] == shipped.digest()
    assert len(unit.inputs()["demos"]) == 3  # recorded when the unit is sent, not keyed
    other = {**study.demonstration_sources("Pendulum-v1"), "shipped_expert": "another"}
    monkeypatch.setattr(study, "demonstration_sources", lambda env_id: other)
    assert study.variant_unit("Pendulum-v1", variant).key != unit.key


def test_the_ablation_plot_draws_every_series_with_its_interval():
    rng = np.random.default_rng(0)
    ablation = study.ABLATIONS["CartPole-v1"][1]  # number of demonstrations: GAN and BC
    rows = {v.name: {"returns": rng.normal(300, 50, size=(5, 10)).tolist()}
            for points in ablation.series.values() for _, v in points}
    fig, ax = plt.subplots()
    figures.ablation_plot(ax, ablation, rows, expert=500.0)
    assert len(ax.containers) == len(ablation.series)  # one errorbar per series
    labels = [text.get_text() for text in ax.get_legend().get_texts()]
    assert "GAN (95% interval)" in labels and "TRPO expert" in labels
    plt.close(fig)


def test_the_gan_defaults_are_the_study_base_before_its_choice():
    from oneshot import gan
    config = gan.GANConfig("CartPole-v1")
    assert {name: getattr(config, name) for name in study.BASE} == study.BASE
