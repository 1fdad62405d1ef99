import torch

from oneshot import bc, cores, gan


def test_seed_groups_are_consecutive_and_as_even_as_possible():
    assert cores.seed_groups([0, 1, 2, 3, 4], 2) == [[0, 1, 2], [3, 4]]
    assert cores.seed_groups([7], 2) == [[7]]
    assert cores.seed_groups([1, 2], 8) == [[1], [2]]


def test_seeds_split_over_processes_give_the_stack_bit_for_bit(cartpole_demo):
    config = gan.default_config("CartPole-v1", samples=2_008)
    for train in (gan.train, bc.train):
        stack = train(config, cartpole_demo, [0, 1, 2])
        split = cores.train_on_cores(train, config, cartpole_demo, [0, 1, 2], processes=2)
        assert split.seeds == [0, 1, 2] and split.samples == stack.samples
        assert split.curves == stack.curves
        networks = ["generator", "discriminator"] if train is gan.train else ["generator"]
        for network in networks:
            assert getattr(split, network).count == 3
            for k in range(3):
                expected = getattr(stack, network).export(k)
                for name, weight in getattr(split, network).export(k).items():
                    assert torch.equal(weight, expected[name]), (network, k, name)
