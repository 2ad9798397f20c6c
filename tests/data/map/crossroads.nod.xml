<nodes>
 <node id="C" x="0" y="0" type="priority"/>
 <node id="W" x="-100" y="0"/><node id="E" x="100" y="0"/>
 <node id="S" x="0" y="-100"/><node id="N" x="0" y="100"/>
</nodes>
