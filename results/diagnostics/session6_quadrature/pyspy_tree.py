import collections,re,sys
target=sys.argv[1]; depth=int(sys.argv[2]) if len(sys.argv)>2 else 1
tot=0; child=collections.Counter(); tin=0
for line in open(sys.argv[3] if len(sys.argv) > 3 else 'sim10.txt'):
    stack, n = line.rsplit(' ',1); n=int(n)
    names=[re.sub(r'\s*\(.*','',f) for f in stack.split(';')]
    if any(target in x for x in names):
        i=max(k for k,x in enumerate(names) if target in x)
        tin+=n
        child[';'.join(x[:90] for x in names[i+1:i+1+depth]) or '<self>']+=n
print(target,tin)
for f,n in child.most_common(15): print(f"{100*n/tin:5.1f}% {f}")
