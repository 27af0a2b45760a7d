"""Hand-made glTF test scenes used to verify the Mitsuba converter (orientation, emitter
sidedness, mirrored nodes, point-light units, furnace). Usage: python3 selftest_scenes.py OUTDIR

Scenes: cornell.gltf (all five material kinds + point light), orient.gltf (red = camera right,
green = top, blue = centre; rotated camera), orient-back.gltf (same quads facing away: black),
mirrored.gltf (orient.gltf under a scale [-1,1,1] parent + child matrix: identical image),
furnace-emissive.gltf (albedo 0.5, emission 0.5 inside a sphere: 1.0 everywhere),
pointlight.gltf (I = 2 W/sr 1 m above a rho = 0.5 floor: centre radiance 1/pi),
cornell-lamp-only.gltf / cornell-lamp-up.gltf (lamp facing down / up).
"""
import base64, json, math, sys
import numpy as np

class B:
    def __init__(s): s.doc={"asset":{"version":"2.0"},"scenes":[{"nodes":[]}],"scene":0,"nodes":[],"meshes":[],"materials":[],"accessors":[],"bufferViews":[],"buffers":[],"extensionsUsed":[]}; s.bin=bytearray()
    def acc(s,arr,typ,target):
        arr=np.ascontiguousarray(arr)
        while len(s.bin)%4: s.bin.append(0)
        off=len(s.bin); s.bin+=arr.tobytes()
        s.doc["bufferViews"].append({"buffer":0,"byteOffset":off,"byteLength":arr.nbytes,"target":target})
        a={"bufferView":len(s.doc["bufferViews"])-1,"componentType":5126 if arr.dtype==np.float32 else 5125,"count":len(arr),"type":typ}
        if typ=="VEC3": a["min"]=arr.min(0).tolist(); a["max"]=arr.max(0).tolist()
        s.doc["accessors"].append(a); return len(s.doc["accessors"])-1
    def mat(s,name,**kw):
        m={"name":name,"pbrMetallicRoughness":{"baseColorFactor":list(kw.get("base",[0.8,0.8,0.8]))+[1],"metallicFactor":kw.get("metallic",0.0),"roughnessFactor":kw.get("rough",1.0)}}
        ext={}
        if "emit" in kw:
            m["emissiveFactor"]=[1,1,1]; ext["KHR_materials_emissive_strength"]={"emissiveStrength":kw["emit"]}
        if kw.get("glass"):
            ext["KHR_materials_transmission"]={"transmissionFactor":1.0}; ext["KHR_materials_ior"]={"ior":kw.get("ior",1.5)}
        if ext: m["extensions"]=ext
        s.doc["materials"].append(m); return len(s.doc["materials"])-1
    def mesh(s,name,pos,nrm,idx,mat,node_extra=None):
        prim={"attributes":{"POSITION":s.acc(np.asarray(pos,np.float32),"VEC3",34962)},"indices":s.acc(np.asarray(idx,np.uint32).reshape(-1),"SCALAR",34963),"material":mat}
        if nrm is not None: prim["attributes"]["NORMAL"]=s.acc(np.asarray(nrm,np.float32),"VEC3",34962)
        s.doc["meshes"].append({"name":name,"primitives":[prim]})
        node={"name":name,"mesh":len(s.doc["meshes"])-1}; node.update(node_extra or {})
        s.node(node)
    def node(s,n): s.doc["nodes"].append(n); s.doc["scenes"][0]["nodes"].append(len(s.doc["nodes"])-1)
    def quad(s,name,p0,p1,p2,p3,mat,normals=True):
        # CCW p0,p1,p2,p3 seen from the front
        P=np.array([p0,p1,p2,p3],float); n=np.cross(P[1]-P[0],P[2]-P[0]); n/=np.linalg.norm(n)
        s.mesh(name,P,np.tile(n,(4,1)) if normals else None,[0,1,2,0,2,3],mat)
    def box(s,name,lo,hi,mat):
        x0,y0,z0=lo; x1,y1,z1=hi
        faces=[ # each CCW from outside
         [(x0,y0,z1),(x1,y0,z1),(x1,y1,z1),(x0,y1,z1)], [(x1,y0,z0),(x0,y0,z0),(x0,y1,z0),(x1,y1,z0)],
         [(x1,y0,z1),(x1,y0,z0),(x1,y1,z0),(x1,y1,z1)], [(x0,y0,z0),(x0,y0,z1),(x0,y1,z1),(x0,y1,z0)],
         [(x0,y1,z1),(x1,y1,z1),(x1,y1,z0),(x0,y1,z0)], [(x0,y0,z0),(x1,y0,z0),(x1,y0,z1),(x0,y0,z1)]]
        P=[];N=[];I=[]
        for f in faces:
            f=np.array(f,float); n=np.cross(f[1]-f[0],f[2]-f[0]); n/=np.linalg.norm(n); b=len(P)
            P+=list(f); N+=[n]*4; I+=[b,b+1,b+2,b,b+2,b+3]
        s.mesh(name,P,N,I,mat)
    def sphere(s,name,c,r,mat,inward=False,nu=48,nv=24):
        P=[];N=[];I=[]
        for j in range(nv+1):
            th=math.pi*j/nv
            for i in range(nu+1):
                ph=2*math.pi*i/nu; n=np.array([math.sin(th)*math.cos(ph),math.cos(th),math.sin(th)*math.sin(ph)])
                P.append(np.array(c)+r*n); N.append(-n if inward else n)
        for j in range(nv):
            for i in range(nu):
                a=j*(nu+1)+i; b=a+nu+1
                # outward CCW: (a, a+1, b) ... check with cross below and fix
                t1=[a,a+1,b]; t2=[a+1,b+1,b]
                for t in (t1,t2):
                    p=[P[k] for k in t]; g=np.cross(p[1]-p[0],p[2]-p[0])
                    if np.linalg.norm(g)<1e-12: continue
                    ctr=(p[0]+p[1]+p[2])/3-np.array(c)
                    out=np.dot(g,ctr)>0
                    if out==inward: t=[t[0],t[2],t[1]]
                    I+=t
        s.mesh(name,P,N,I,mat)
    def camera(s,pos,yfov_deg,rot=None,aspect=None):
        cam={"type":"perspective","perspective":{"yfov":math.radians(yfov_deg),"znear":0.01}}
        if aspect: cam["perspective"]["aspectRatio"]=aspect
        s.doc.setdefault("cameras",[]).append(cam)
        n={"name":"camera","camera":len(s.doc["cameras"])-1,"translation":list(pos)}
        if rot: n["rotation"]=rot
        s.node(n)
    def point(s,pos,color,intensity):
        s.doc.setdefault("extensions",{}).setdefault("KHR_lights_punctual",{"lights":[]})["lights"].append({"type":"point","color":color,"intensity":intensity})
        s.node({"name":"pointlight","translation":list(pos),"extensions":{"KHR_lights_punctual":{"light":len(s.doc["extensions"]["KHR_lights_punctual"]["lights"])-1}}})
    def save(s,path,w,h):
        s.doc["scenes"][0]["extras"]={"width":w,"height":h}
        s.doc["buffers"]=[{"byteLength":len(s.bin),"uri":"data:application/octet-stream;base64,"+base64.b64encode(bytes(s.bin)).decode()}]
        used=set()
        for m in s.doc["materials"]: used|=set(m.get("extensions",{}))
        if "extensions" in s.doc: used.add("KHR_lights_punctual")
        s.doc["extensionsUsed"]=sorted(used)
        json.dump(s.doc,open(path,"w"),indent=1)

def cornell(path,lamp_up=False,point=True):
    b=B()
    white=b.mat("white",base=[0.75,0.75,0.75]); red=b.mat("red",base=[0.75,0.1,0.1]); green=b.mat("green",base=[0.1,0.75,0.1])
    light=b.mat("light",base=[0.8,0.8,0.8],emit=10.0)
    mirror=b.mat("mirror",base=[0.9,0.9,0.9],metallic=1.0,rough=0.0)
    gold=b.mat("gold",base=[1.0,0.7,0.3],metallic=1.0,rough=0.3)
    glass=b.mat("glass",glass=True,rough=0.0,ior=1.5)
    # room [-1,1] x [0,2] x [-1,1], open at z=+1
    b.quad("floor",(-1,0,1),(1,0,1),(1,0,-1),(-1,0,-1),white)       # normal +y
    b.quad("ceiling",(-1,2,-1),(1,2,-1),(1,2,1),(-1,2,1),white)     # normal -y
    b.quad("back",(-1,0,-1),(1,0,-1),(1,2,-1),(-1,2,-1),white)      # normal +z
    b.quad("left_red",(-1,0,1),(-1,0,-1),(-1,2,-1),(-1,2,1),red)    # normal +x
    b.quad("right_green",(1,0,-1),(1,0,1),(1,2,1),(1,2,-1),green)   # normal -x
    lamp=[(-0.3,1.98,-0.3),(0.3,1.98,-0.3),(0.3,1.98,0.3),(-0.3,1.98,0.3)]
    b.quad("lamp",*(lamp[::-1] if lamp_up else lamp),light)  # faces down (CCW seen from below)
    b.box("mirror_box",(-0.75,0,-0.6),(-0.25,1.1,-0.1),mirror)      # on the left (red side)
    b.box("gold_box",(0.3,0,0.0),(0.7,0.4,0.4),gold)                # front right
    b.sphere("glass_ball",(0.35,0.75,-0.45),0.3,glass)
    if point: b.point((0.6,1.6,0.6),[1.0,0.9,0.8],1.0)
    b.camera((0,1,3.6),40.0)
    b.save(path,64,64)

def orient(path,back=False):
    """Asymmetric: red quad at camera-right (+X of the camera), a green one at the top.
    Camera is rotated 90 deg about Y (looks down world -X) to exercise the rotation."""
    b=B()
    red=b.mat("red_right",base=[0,0,0],emit=1.0); red_m=b.doc["materials"][red]; red_m["emissiveFactor"]=[1,0,0]
    green=b.mat("green_top",base=[0,0,0],emit=1.0); b.doc["materials"][green]["emissiveFactor"]=[0,1,0]
    blue=b.mat("blue_center",base=[0,0,0],emit=1.0); b.doc["materials"][blue]["emissiveFactor"]=[0,0,1]
    # camera at origin rotated +90 deg about Y: local -Z -> world -X, local +X -> world -Z
    q=[0,math.sin(math.pi/4),0,math.cos(math.pi/4)]
    b.camera((0,0,0),60.0,rot=q)
    # plane at x=-3 facing +x; camera right = world -Z
    quads=[("right",[(-3,-0.3,-1.5),(-3,-0.3,-0.9),(-3,0.3,-0.9),(-3,0.3,-1.5)],red),
           ("top",[(-3,0.9,-0.3),(-3,0.9,0.3),(-3,1.5,0.3),(-3,1.5,-0.3)],green),
           ("center",[(-3,-0.2,-0.2),(-3,-0.2,0.2),(-3,0.2,0.2),(-3,0.2,-0.2)],blue)]
    for name,q,m in quads:
        if not back: q=q[::-1]   # reversed order: CCW seen from the camera (+X side)
        b.quad(name,*q,m)
    b.save(path,64,48)

def furnace(path):
    b=B()
    m=b.mat("furnace",base=[0.5,0.5,0.5],emit=0.5)
    b.sphere("shell",(0,0,0),1.0,m,inward=True)
    b.camera((0.2,-0.1,0.3),60.0)
    b.save(path,32,32)

def pointtest(path):
    """Point light 1 m above an infinite-ish white floor (albedo 0.5), camera looking down."""
    b=B()
    white=b.mat("white",base=[0.5,0.5,0.5])
    b.quad("floor",(-50,0,50),(50,0,50),(50,0,-50),(-50,0,-50),white)
    b.point((0,1,0),[1,1,1],2.0)
    q=[-math.sin(math.pi/4),0,0,math.cos(math.pi/4)]  # -90 about X: look down -Y
    b.camera((0,3,0),10.0,rot=q)
    b.save(path,16,16)

if __name__=="__main__":
    d=sys.argv[1]
    cornell(f"{d}/cornell.gltf"); orient(f"{d}/orient.gltf"); orient(f"{d}/orient-back.gltf",back=True); furnace(f"{d}/furnace-emissive.gltf"); pointtest(f"{d}/pointlight.gltf")

def mirrored(path):
    """orient.gltf's quads authored at x=+3 (facing -X, i.e. the origin) under a parent with
    scale (-1,1,1) and a child matrix: must render exactly like orient.gltf."""
    b=B()
    mats=[]
    for name,col in (("red_right",[1,0,0]),("green_top",[0,1,0]),("blue_center",[0,0,1])):
        m=b.mat(name,base=[0,0,0],emit=1.0); b.doc["materials"][m]["emissiveFactor"]=col; mats.append(m)
    q=[0,math.sin(math.pi/4),0,math.cos(math.pi/4)]
    b.camera((0,0,0),60.0,rot=q)
    quads=[("right",[(-3,-0.3,-1.5),(-3,-0.3,-0.9),(-3,0.3,-0.9),(-3,0.3,-1.5)]),
           ("top",[(-3,0.9,-0.3),(-3,0.9,0.3),(-3,1.5,0.3),(-3,1.5,-0.3)]),
           ("center",[(-3,-0.2,-0.2),(-3,-0.2,0.2),(-3,0.2,0.2),(-3,0.2,-0.2)])]
    parent={"name":"mirror_parent","scale":[-1,1,1],"children":[]}
    b.node(parent)
    for (name,qd),m in zip(quads,mats):
        qd=[(-x-1.0,y,z) for (x,y,z) in qd]   # at x=+2 locally (+1 from the child matrix), CCW front = -X locally
        P=np.array(qd,float); n=np.cross(P[1]-P[0],P[2]-P[0]); n/=np.linalg.norm(n)
        prim={"attributes":{"POSITION":b.acc(P.astype(np.float32),"VEC3",34962),"NORMAL":b.acc(np.tile(n,(4,1)).astype(np.float32),"VEC3",34962)},
              "indices":b.acc(np.array([0,1,2,0,2,3],np.uint32),"SCALAR",34963),"material":m}
        b.doc["meshes"].append({"name":name,"primitives":[prim]})
        # child: matrix translating +1 in x (column-major)
        b.doc["nodes"].append({"name":name,"mesh":len(b.doc["meshes"])-1,"matrix":[1,0,0,0, 0,1,0,0, 0,0,1,0, 1,0,0,1]})
        parent["children"].append(len(b.doc["nodes"])-1)
    b.save(path,64,48)

mirrored(sys.argv[1]+"/mirrored.gltf")
cornell(sys.argv[1]+"/cornell-lamp-only.gltf",point=False)
cornell(sys.argv[1]+"/cornell-lamp-up.gltf",lamp_up=True,point=False)
