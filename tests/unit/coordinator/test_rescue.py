"""Persons from the scouts' reports: duplicates merged, distinct persons kept apart, served
nearest first."""

from __future__ import annotations

import numpy as np

from coordinator.rescue import PersonStatus, merge_report, next_person


def test_noisy_repeated_reports_of_one_person_from_two_drones_make_one_person() -> None:
    rng = np.random.default_rng(0)
    persons: list = []
    truth = np.array([12.0, 7.0, 0.1])
    news = []
    for k in range(40):
        noisy = truth + rng.normal(0, 0.08, 3)
        _, new = merge_report(persons, tuple(noisy), "d1" if k % 2 else "d2", 0.2 * k, 1.0)
        news.append(new)
    assert len(persons) == 1 and news.count(True) == 1
    p = persons[0]
    assert p.reports == 40 and p.seen_by == {"d1", "d2"} and p.found_by == "d2"
    assert np.linalg.norm(p.position - truth) < 0.05  # the mean beats one report's noise


def test_two_persons_3_m_apart_stay_two() -> None:
    rng = np.random.default_rng(1)
    persons: list = []
    for k in range(30):
        for x in (10.0, 13.0):
            merge_report(persons, (x + rng.normal(0, 0.08), 5.0 + rng.normal(0, 0.08), 0.1),
                         "d1", float(k), 1.0)
    assert len(persons) == 2
    assert sorted(round(float(p.position[0])) for p in persons) == [10, 13]
    assert all(p.reports == 30 for p in persons)


def test_the_nearest_waiting_person_is_served_first() -> None:
    persons: list = []
    for x in (20.0, 5.0, 12.0):
        merge_report(persons, (x, 1.0, 0.1), "d1", 0.0, 1.0)
    assert next_person(persons, (1.0, 1.0)).position[0] == 5.0
    persons[1].status = PersonStatus.DELIVERED
    assert next_person(persons, (5.0, 1.0)).position[0] == 12.0
    for p in persons:
        p.status = PersonStatus.DISPATCHED
    assert next_person(persons, (5.0, 1.0)) is None
