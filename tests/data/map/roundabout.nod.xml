<nodes>
  <node id="RN" x="0.00" y="20.00" type="priority"/>
  <node id="ON" x="0.00" y="120.00"/>
  <node id="RW" x="-20.00" y="0.00" type="priority"/>
  <node id="OW" x="-120.00" y="0.00"/>
  <node id="RS" x="-0.00" y="-20.00" type="priority"/>
  <node id="OS" x="-0.00" y="-120.00"/>
  <node id="RE" x="20.00" y="0.00" type="priority"/>
  <node id="OE" x="120.00" y="0.00"/>
</nodes>
