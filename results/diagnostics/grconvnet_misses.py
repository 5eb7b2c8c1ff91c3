import json, numpy as np, torch, sys
import matplotlib; matplotlib.use("Agg"); import matplotlib.pyplot as plt
from drake_manip.datasets.jacquard import JacquardDataset
from drake_manip.models.grconvnet_training import CropSpec, GraspTrainingSet, best_rectangle
from drake_manip.models.weights import load_grconvnet, read_metadata
from drake_manip.grasp import GraspRectangle, rectangle_metric, iou
from drake_manip.models.inference import decode_maps
torch.set_num_threads(1)
w=sys.argv[1]
m=load_grconvnet(w); crop=CropSpec(*json.loads(read_metadata(w)["input_crop"]))
ds=GraspTrainingSet(JacquardDataset("data/synthetic/test"),crop,in_channels=m.in_channels)
fails=[]
for i in range(len(ds)):
    x,y,truths=ds[i]
    with torch.inference_mode(): maps=torch.cat(m(x[None]),1)[0].numpy()
    g=best_rectangle(maps); T=[GraspRectangle(t) for t in truths]
    if not rectangle_metric(g,T,iou_threshold=0.25):
        best=max(T,key=lambda t: iou(g,t)); d=np.linalg.norm(np.array([t.center for t in T])-g.center,axis=1)
        near=T[int(np.argmin(d))]
        fails.append((i,g,T,maps))
        print(i, "ntruth",len(T),"pred c",np.round(g.center,1),"ang",round(np.rad2deg(g.angle)),"w",round(g.width,1),
              "| nearest truth d",round(d.min(),1),"ang",round(np.rad2deg(near.angle)),"w",round(near.width,1),"maxIoU",round(iou(g,best),2), "Qmax", round(float(decode_maps(maps)[0].max()),2))
print(len(fails),"fails of",len(ds))
fig,axes=plt.subplots(3,6,figsize=(18,9))
for k,(i,g,T,maps) in enumerate(fails[:9]):
    s=ds.network_sample(i); ax=axes.flat[2*k]; ax.imshow(s.rgb)
    for t in T[:40]: ax.add_patch(plt.Polygon(t.polygon,fill=False,edgecolor="red",lw=0.5))
    ax.add_patch(plt.Polygon(g.polygon,fill=False,edgecolor="lime",lw=2)); ax.set_title(str(i)); ax.axis("off")
    axes.flat[2*k+1].imshow(decode_maps(maps)[0],cmap="jet"); axes.flat[2*k+1].axis("off")
fig.tight_layout(); fig.savefig("/tmp/diag/fails.png",dpi=60)
