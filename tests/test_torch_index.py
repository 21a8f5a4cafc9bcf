"""hcm/torch_index.py: gathers by index_select, the same values and gradients as advanced indexing."""

import torch

from hcm.torch_index import take, take_pairs


def test_take_matches_advanced_indexing_in_values_and_gradients():
    g = torch.Generator().manual_seed(0)
    x = torch.randn(5, 7, 3, generator=g, dtype=torch.float64)
    index = torch.tensor([[0, 6, 6], [2, 2, 1]])                  # repeated: gradients must add up
    for dim, ref in [(0, lambda a: a[index.clamp(max=4)]), (1, lambda a: a[:, index]), (-1, lambda a: a[..., index.clamp(max=2)])]:
        idx = index.clamp(max=x.shape[dim] - 1)
        a = x.clone().requires_grad_(True)
        b = x.clone().requires_grad_(True)
        out, want = take(a, idx, dim), ref(b)
        assert out.shape == want.shape and torch.equal(out, want)
        w = torch.randn(out.shape, generator=g, dtype=torch.float64)
        (out * w).sum().backward()
        (want * w).sum().backward()
        assert torch.allclose(a.grad, b.grad, rtol=0, atol=1e-12)
        assert out.grad_fn.next_functions[0][0].__class__.__name__ == "IndexSelectBackward0"


def test_take_pairs_is_x_at_first_second():
    x = torch.arange(4 * 5 * 2.0).reshape(4, 5, 2)
    first, second = torch.tensor([0, 3, 3]), torch.tensor([4, 0, 4])
    assert torch.equal(take_pairs(x, first, second), x[first, second])
