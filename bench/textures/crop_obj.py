# Keeps the faces of an OBJ whose centroid lies in a box, with the v and vt they use (indices
# renumbered; mtllib, usemtl, o and g kept): a piece of a large model to solve and render.
#   python3 crop_obj.py IN.obj OUT.obj X0 Y0 Z0 X1 Y1 Z1
# OUT.obj names IN.obj's MTL file: put it (and its textures) beside OUT.obj.
import sys
src, dst = sys.argv[1], sys.argv[2]
lo = list(map(float, sys.argv[3:6])); hi = list(map(float, sys.argv[6:9]))
vs, vts, out_v, out_vt, vmap, vtmap, lines = [], [], [], [], {}, {}, []
def ref(i, n): i = int(i); return i - 1 if i > 0 else n + i
for line in open(src):
    t = line.split()
    if not t: continue
    if t[0] == 'v': vs.append(line)
    elif t[0] == 'vt': vts.append(line)
    elif t[0] in ('mtllib', 'usemtl', 'o', 'g'): lines.append(line)
    elif t[0] == 'f':
        corners = [c.split('/') for c in t[1:]]
        pts = [list(map(float, vs[ref(c[0], len(vs))].split()[1:4])) for c in corners]
        cen = [sum(p[k] for p in pts) / len(pts) for k in range(3)]
        if not all(lo[k] <= cen[k] <= hi[k] for k in range(3)): continue
        f = []
        for c in corners:
            vi = ref(c[0], len(vs))
            if vi not in vmap: vmap[vi] = len(out_v) + 1; out_v.append(vs[vi])
            s = str(vmap[vi])
            if len(c) > 1 and c[1]:
                ti = ref(c[1], len(vts))
                if ti not in vtmap: vtmap[ti] = len(out_vt) + 1; out_vt.append(vts[ti])
                s += '/' + str(vtmap[ti])
            f.append(s)
        lines.append('f ' + ' '.join(f) + '\n')
with open(dst, 'w') as o:
    o.write('# lost_empire.obj cropped to the box %s - %s\n' % (lo, hi))
    o.writelines(out_v); o.writelines(out_vt)
    o.writelines(lines)
print(sum(1 for l in lines if l.startswith('f ')), 'faces')
