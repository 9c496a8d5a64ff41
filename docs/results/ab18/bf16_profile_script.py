import sys, time, torch
sys.path.insert(0, '/work/main/benchmarks')
from model import fake_batch
from php_cli.model.config import preset
from php_cli.model.loss import PHPLoss
from php_cli.model.network import PHPNet
from torch.profiler import profile, ProfilerActivity
torch.set_num_threads(1)
mode = sys.argv[1]
torch.manual_seed(0)
cfg = preset('small', nd=30, np=20)
net = PHPNet(cfg).train()
loss_fn = PHPLoss(cfg)
opt = torch.optim.AdamW(net.parameters(), lr=1e-4)
images, target, gt = fake_batch(cfg, 16)
if 'cl' in mode:
    net = net.to(memory_format=torch.channels_last)
def step():
    with torch.autocast('cpu', dtype=torch.bfloat16, enabled='bf16' in mode):
        out = net(images, target)
    out = {k: v.float() for k, v in out.items()}
    losses = loss_fn(out, gt)
    opt.zero_grad(set_to_none=True)
    losses['loss'].backward()
    opt.step()
for _ in range(2): step()
t0=time.perf_counter()
for _ in range(4): step()
print(mode, 'step s', (time.perf_counter()-t0)/4)
with profile(activities=[ProfilerActivity.CPU]) as prof:
    for _ in range(2): step()
print(prof.key_averages().table(sort_by='self_cpu_time_total', row_limit=25))
