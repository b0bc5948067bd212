"""ProjectedOptimizer as a torch.optim.Optimizer: schedulers, state dicts, zero_grad, AMP."""

import copy
import io

import numpy as np
import pytest

import proxreg

torch = pytest.importorskip("torch")
torch.set_num_threads(1)

from proxreg_rl.wrappers import ProjectedOptimizer  # noqa: E402  (imports torch)

K = proxreg.Box([-1] * 4, [1] * 4) - proxreg.Ball([0] * 4, 0.9)   # non-convex
TARGET = torch.tensor([[0.1, -0.2], [0.05, 0.3]], dtype=torch.float64)  # unsafe: in the ball


def _problem(dtype=torch.float64, seed=0):
    gen = torch.Generator().manual_seed(seed)
    w = torch.nn.Parameter(torch.rand(2, 2, generator=gen, dtype=dtype) * 0.2)
    b = torch.nn.Parameter(torch.randn(3, generator=gen, dtype=dtype))
    return w, b


def _loss(w, b):
    return ((w - TARGET.to(w.dtype)) ** 2).sum() + ((b - 1.0) ** 2).sum()


def test_it_is_an_optimizer_and_a_scheduler_drives_its_learning_rate():
    w, b = _problem()
    inner = torch.optim.SGD([w, b], lr=0.2, momentum=0.5)
    opt = ProjectedOptimizer(inner, [w], K)
    assert isinstance(opt, torch.optim.Optimizer)
    sched = torch.optim.lr_scheduler.StepLR(opt, step_size=3, gamma=0.5)
    lrs = []
    for _ in range(9):
        opt.zero_grad()
        _loss(w, b).backward()
        opt.step()
        sched.step()
        lrs.append(inner.param_groups[0]["lr"])
        assert K.contains(w.detach().reshape(-1).numpy())
    assert lrs == pytest.approx([0.2, 0.2, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05, 0.025])
    assert opt.param_groups is inner.param_groups and opt.state is inner.state
    assert sched.get_last_lr() == [0.025]
    # the other schedulers that check isinstance(optimizer, Optimizer)
    torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=5)
    torch.optim.lr_scheduler.ReduceLROnPlateau(opt)


def test_zero_grad_clears_the_gradients():
    w, b = _problem()
    opt = ProjectedOptimizer(torch.optim.Adam([w, b], lr=0.1), [w], K)
    _loss(w, b).backward()
    assert w.grad is not None
    opt.zero_grad()
    assert w.grad is None and b.grad is None
    _loss(w, b).backward()
    opt.zero_grad(set_to_none=False)
    assert torch.equal(w.grad, torch.zeros_like(w))


def _train(opt, w, b, steps):
    for _ in range(steps):
        opt.zero_grad()
        _loss(w, b).backward()
        opt.step()


def test_state_dict_round_trip_resumes_the_same_trajectory():
    # reference: 10 uninterrupted steps
    w, b = _problem()
    opt = ProjectedOptimizer(torch.optim.Adam([w, b], lr=0.05), [w], K)
    _train(opt, w, b, 10)
    w_ref, b_ref = w.detach().clone(), b.detach().clone()
    # 5 steps, save through torch.save, load into a fresh copy, 5 more steps
    w, b = _problem()
    opt = ProjectedOptimizer(torch.optim.Adam([w, b], lr=0.05), [w], K)
    _train(opt, w, b, 5)
    buf = io.BytesIO()
    torch.save({"w": w.detach(), "b": b.detach(), "opt": opt.state_dict()}, buf)
    buf.seek(0)
    ckpt = torch.load(buf)
    assert ckpt["opt"].keys() == opt.optimizer.state_dict().keys()
    w2 = torch.nn.Parameter(ckpt["w"].clone())
    b2 = torch.nn.Parameter(ckpt["b"].clone())
    opt2 = ProjectedOptimizer(torch.optim.Adam([w2, b2], lr=0.9), [w2], K)
    opt2.load_state_dict(ckpt["opt"])
    assert opt2.param_groups[0]["lr"] == 0.05  # the loaded hyper-parameters
    assert opt2.param_groups is opt2.optimizer.param_groups  # still shared after loading
    assert opt2.state is opt2.optimizer.state and len(opt2.state) == 2
    _train(opt2, w2, b2, 5)
    torch.testing.assert_close(w2.detach(), w_ref, rtol=0, atol=0)
    torch.testing.assert_close(b2.detach(), b_ref, rtol=0, atol=0)
    # the state dict also loads into a plain optimizer (it is the wrapped one's)
    torch.optim.Adam([w2, b2], lr=0.1).load_state_dict(copy.deepcopy(ckpt["opt"]))


def test_grad_scaler_steps_projects_and_skips_on_inf():
    w, b = _problem(torch.float32)
    inner = torch.optim.SGD([w, b], lr=0.1)
    opt = ProjectedOptimizer(inner, [w], K)
    scaler = torch.amp.GradScaler("cpu", init_scale=2.0 ** 10)
    moved = 0
    for _ in range(8):
        opt.zero_grad()
        with torch.autocast(device_type="cpu", dtype=torch.bfloat16):
            loss = _loss(w, b)
        scaler.scale(loss).backward()
        scaler.step(opt)
        scaler.update()
        assert K.contains(w.detach().double().reshape(-1).numpy(), tol=1e-6)
        moved += opt.last_result.distance > 0
    assert moved > 0  # the projection was active under AMP
    assert scaler.get_scale() == 2.0 ** 10  # no step was skipped
    # an inf gradient: the scaler skips the step, nothing moves, nothing is projected
    before, last = w.detach().clone(), opt.last_result
    opt.zero_grad()
    (w.sum() * float("inf")).backward()
    scaler.step(opt)
    scaler.update()
    assert torch.equal(w.detach(), before) and opt.last_result is last
    assert scaler.get_scale() < 2.0 ** 10


def test_step_hooks_and_closure_work():
    w, b = _problem()
    opt = ProjectedOptimizer(torch.optim.SGD([w, b], lr=0.1), [w], K)
    calls = []
    opt.register_step_pre_hook(lambda o, a, k: calls.append("pre"))
    opt.register_step_post_hook(lambda o, a, k: calls.append("post"))

    def closure():
        opt.zero_grad()
        loss = _loss(w, b)
        loss.backward()
        return loss

    loss = opt.step(closure)
    assert calls == ["pre", "post"] and float(loss.detach()) > 0
    assert K.contains(w.detach().reshape(-1).numpy())
    with pytest.raises(TypeError, match="already a ProjectedOptimizer"):
        ProjectedOptimizer(opt, [w], K)


def test_projection_matches_proxreg_project_after_each_step():
    w, b = _problem()
    inner = torch.optim.SGD([w, b], lr=0.3)
    opt = ProjectedOptimizer(inner, [w], K)
    for _ in range(5):
        opt.zero_grad()
        _loss(w, b).backward()
        # what SGD alone would produce, then projected by proxreg
        raw = (w.detach() - 0.3 * w.grad).reshape(-1).numpy()
        ref = proxreg.project(K, raw)
        opt.step()
        np.testing.assert_allclose(w.detach().reshape(-1).numpy(), ref.x, atol=1e-12)
        assert opt.last_result.distance == pytest.approx(ref.distance, abs=1e-12)
